# The paper's record (PEER NGA RSN879, Landers 1992, Lucerne 260). Point this at your own copy.
source: ${record:RSN879_LANDERS_LCN260.AT2}

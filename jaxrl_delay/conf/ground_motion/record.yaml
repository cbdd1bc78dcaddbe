# Any PEER .AT2 file, or a text file (one column with dt=..., or two columns time, acceleration).
source: ???

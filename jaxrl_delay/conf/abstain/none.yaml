# No abstention: the final greedy policy acts everywhere.
margins: []

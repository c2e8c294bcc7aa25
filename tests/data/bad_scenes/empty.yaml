# field: -
# defect: no document at all, only these comments

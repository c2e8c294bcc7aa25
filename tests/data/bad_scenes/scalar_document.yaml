# field: -
# defect: the document is a number, not a mapping
42

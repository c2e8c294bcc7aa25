# field: -
# defect: the document is a list, not a mapping
- name: base
- name: other

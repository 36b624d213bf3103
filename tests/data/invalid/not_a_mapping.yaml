# expect: the spec must be a mapping of fields, got list
# problems: 1
# The document must be a mapping.
- format: fjm-verify/spec/1
- name: x

# expect: --config
- name: paper

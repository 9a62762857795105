# test case invalid/top_level_list: findings in expected.txt
- schema_version: 1
- name: tiny_arm

# test case invalid/recursive_alias: findings in expected.txt
schema_version: 1
name: &loop [*loop]

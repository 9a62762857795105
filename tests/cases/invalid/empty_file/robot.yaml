# test case invalid/empty_file: findings in expected.txt
# only a comment

# and another

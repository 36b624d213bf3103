# expect: the file is empty
# problems: 1
# A file with nothing but comments.


# Broken on purpose: engine/lesson/src/lesson_test.cc checks the problem below is reported.
# expect: line=3 key= message=map
- version: 1

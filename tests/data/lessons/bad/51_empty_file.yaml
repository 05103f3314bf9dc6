# Broken on purpose: engine/lesson/src/lesson_test.cc checks the problem below is reported.
# expect: line=0 key= message=empty


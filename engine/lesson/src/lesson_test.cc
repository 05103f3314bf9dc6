#include <gtest/gtest.h>

#include "sar/lesson/lesson.h"

TEST(Lesson, Placeholder) { SUCCEED(); }

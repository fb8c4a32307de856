// cmake/pch.h and GoogleTest, for the test programs (VIEWAUG_PCH).
#pragma once

#include "pch.h"

#include <gtest/gtest.h>

#include "geneatlas/core/text.h"

#include <gtest/gtest.h>

namespace geneatlas {
namespace {

TEST(Utf8, AcceptsWellFormedText) {
  for (const char* text : {"", "Npy", "G\xC3\xA8ne", "\xE2\x80\x93", "\xF0\x9F\xA7\xA0", "\xEF\xBB\xBF",
                           "\xED\x9F\xBF", "\xF4\x8F\xBF\xBF"})
    EXPECT_TRUE(is_valid_utf8(text)) << text;
}

TEST(Utf8, RefusesBadBytesOverlongFormsSurrogatesAndCutSequences) {
  for (const char* text : {"\xFF\xFE",          // the gene name
                           "\xC0\xAE",          // '.' in two bytes (an overlong form)
                           "\xE0\x80\xAE",      // and in three
                           "\xED\xA0\x80",      // a UTF-16 surrogate
                           "\xF4\x90\x80\x80",  // above U+10FFFF
                           "\xF5\x80\x80\x80", "\x80", "ab\xC3", "\xE2\x80", "\xC3\x28"})
    EXPECT_FALSE(is_valid_utf8(text)) << text;
}

}  // namespace
}  // namespace geneatlas

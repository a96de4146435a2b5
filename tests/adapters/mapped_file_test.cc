// Tests for adapters/mapped_file: a mapping holds exactly the file's bytes
// whatever its size and populate mode; files of 2 MiB or more are mapped at
// a 2 MiB-aligned address (what lets a 2 MiB folio of the page cache be
// mapped by one huge page); the probe for that is false below 2 MiB.
#include "adapters/mapped_file.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <string>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::TempDir;
using ::kinematch::testing::WriteAll;

constexpr size_t kHuge = size_t{2} << 20;

std::string RandomBytes(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(rng() & 0xFF);
  return s;
}

TEST(MappedFile, HoldsEveryByteOfTheFileAtEverySizeAndPopulateMode) {
  const std::string path = TempDir() + "/mapped.bin";
  for (size_t size : {size_t{1}, size_t{4095}, size_t{4097}, kHuge - 1, kHuge,
                      kHuge + 1, 2 * kHuge + 12345}) {
    const std::string bytes = RandomBytes(size, static_cast<uint32_t>(size));
    WriteAll(path, bytes);
    for (MappedFile::Populate populate :
         {MappedFile::Populate::kAll, MappedFile::Populate::kOnTouch}) {
      SCOPED_TRACE(
          ::testing::Message()
          << size << " bytes, "
          << (populate == MappedFile::Populate::kAll ? "all" : "on touch"));
      StatusOr<std::shared_ptr<MappedFile>> f =
          MappedFile::Open(path, populate);
      ASSERT_TRUE(f.ok()) << f.status().ToString();
      ASSERT_EQ((*f)->size(), size);
      EXPECT_TRUE(std::string((*f)->data(), (*f)->size()) == bytes);
      const uintptr_t at = reinterpret_cast<uintptr_t>((*f)->data());
      if (size >= kHuge) {
        EXPECT_EQ(at % kHuge, 0u);
      } else {
        EXPECT_FALSE((*f)->FirstHugePageMapped());
      }
    }
  }
}

TEST(MappedFile, AnEmptyFileMapsToNothing) {
  const std::string path = TempDir() + "/empty.bin";
  WriteAll(path, "");
  StatusOr<std::shared_ptr<MappedFile>> f = MappedFile::Open(path);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ((*f)->size(), 0u);
  EXPECT_FALSE((*f)->FirstHugePageMapped());
}

TEST(MappedFile, TheMappingOutlivesTheOpenFile) {
  const std::string path = TempDir() + "/outlive.bin";
  const std::string bytes = RandomBytes(kHuge + 77, 7);
  WriteAll(path, bytes);
  std::shared_ptr<MappedFile> mapped;
  {
    StatusOr<RegularFile> file = OpenRegularFile(path);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    StatusOr<std::shared_ptr<MappedFile>> f =
        MappedFile::Map(*file, path, MappedFile::Populate::kOnTouch);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    mapped = *f;
  }  // the descriptor is closed
  EXPECT_TRUE(std::string(mapped->data(), mapped->size()) == bytes);
}

}  // namespace
}  // namespace kinematch

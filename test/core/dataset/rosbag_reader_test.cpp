#include "../../../src/core/dataset/internal/rosbag_reader.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "bag_writer.h"
#include "carve_ros/core/common/error.h"
#include "dataset_test_util.h"

namespace carve::dataset::internal {
namespace {

using test::BagWriter;

// A bag of `count` 1 KB messages on one topic, in one chunk.
BagWriter bagOf(int count) {
  BagWriter bag;
  bag.addConnection(0, "/data", "std_msgs/String");
  for (int i = 0; i < count; ++i) bag.addMessage(0, 1000 + i, std::string(1024, 'a' + i % 26));
  return bag;
}

// The carve::Error message of scanning `file`, or "accepted".
std::string scanError(const std::filesystem::path& file, std::size_t* messages = nullptr) {
  try {
    RosbagReader reader(file);
    std::size_t n = 0;
    reader.scan([&](const RosbagReader::MessageRef&, const std::uint8_t*) { ++n; });
    if (messages) *messages = n;
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(RosbagReader, Bz2ChunkIsReadBack) {
  test::TempDir dir("rosbag_bz2");
  bagOf(50).write(dir.path() / "ok.bag", "bz2");
  RosbagReader reader(dir.path() / "ok.bag");
  std::vector<RosbagReader::MessageRef> refs;
  reader.scan(
      [&](const RosbagReader::MessageRef& ref, const std::uint8_t*) { refs.push_back(ref); });
  ASSERT_EQ(refs.size(), 50u);
  ASSERT_EQ(reader.connections().size(), 1u);
  EXPECT_EQ(reader.connections()[0].topic, "/data");
  const auto message = reader.readMessage(refs[27]);
  EXPECT_EQ(std::string(message.begin(), message.end()), std::string(1024, 'a' + 1));
}

// A corrupted header claiming 2 GiB is refused by name before anything is allocated.
TEST(RosbagReader, ChunkClaimingMoreThanTheLimitIsRefused) {
  test::TempDir dir("rosbag_huge");
  bagOf(3).write(dir.path() / "huge.bag", "bz2", 2147483648u);
  const std::string error = scanError(dir.path() / "huge.bag");
  EXPECT_NE(error.find("huge.bag: chunk at byte "), std::string::npos) << error;
  EXPECT_NE(error.find("claims an uncompressed size of 2147483648 bytes, above the limit of "
                       "1073741824 (1 GiB)"),
            std::string::npos)
      << error;
}

// Just below the limit, the claim is not allocated up front: the output grows with the data, so
// the lie is found after decompressing what the chunk really holds (3 KB).
TEST(RosbagReader, ChunkClaimingMoreThanItHoldsIsAnError) {
  test::TempDir dir("rosbag_lie");
  bagOf(3).write(dir.path() / "lie.bag", "bz2", RosbagReader::kMaxChunkBytes);
  const std::string error = scanError(dir.path() / "lie.bag");
  EXPECT_NE(error.find("bz2 chunk failed to decompress"), std::string::npos) << error;
  EXPECT_NE(error.find(" of the 1073741824 bytes its header claims"), std::string::npos) << error;
}

TEST(RosbagReader, ChunkHoldingMoreThanItClaimsIsAnError) {
  test::TempDir dir("rosbag_more");
  bagOf(3).write(dir.path() / "more.bag", "bz2", 100);
  const std::string error = scanError(dir.path() / "more.bag");
  EXPECT_NE(error.find("more than the 100 bytes its header claims"), std::string::npos) << error;
}

}  // namespace
}  // namespace carve::dataset::internal

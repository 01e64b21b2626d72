#pragma once
/// @file mcap.hpp
/// The MCAP container (https://mcap.dev/spec, major version 0), written and read from the specification: no C++
/// MCAP library is packaged in Debian. Chunks are compressed with zstd (Debian's libzstd), CRCs are zlib's crc32.
/// Knows records, not messages: the ROS 2 messages in it (CDR, ros2msg schemas) are bag.hpp's, for FILE.mcap.
///
/// What the writer produces, in file order:
///   magic, Header (profile, library)
///   data section:   Chunk records (zstd; each holds the Schema and Channel records first used in it, then
///                   Messages), each followed by one Message Index record per channel it holds; then Data End
///                   (CRC of every byte before it, magic included)
///   summary:        every Schema, every Channel, one Statistics, one Chunk Index per chunk
///   summary offsets one Summary Offset per group above
///   Footer (summary start, summary offset start, CRC of summary through the footer's second field), magic
/// Chunks are flushed as they reach chunk_size bytes uncompressed, so memory stays flat.
///
/// The reader takes the indexed path: footer, summary (CRC checked), chunk indexes; chunks are read, their CRC
/// checked and decompressed one at a time (those that can hold the next message by time), messages handed out in
/// log-time order (ties in file order).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace kf::io::mcap {

/// The 8 magic bytes an MCAP file starts and ends with: 0x89 M C A P 0 \r \n.
inline constexpr std::string_view kMagic{"\x89MCAP0\r\n", 8};

/// Record opcodes (the spec's "Records" section).
enum class Op : std::uint8_t {
  Header = 0x01, Footer = 0x02, Schema = 0x03, Channel = 0x04, Message = 0x05, Chunk = 0x06, MessageIndex = 0x07,
  ChunkIndex = 0x08, Attachment = 0x09, AttachmentIndex = 0x0A, Statistics = 0x0B, Metadata = 0x0C,
  MetadataIndex = 0x0D, SummaryOffset = 0x0E, DataEnd = 0x0F
};

/// zlib's CRC-32 (IEEE 802.3) of @p bytes, continuing from @p crc (0 to start).
std::uint32_t crc32(std::string_view bytes, std::uint32_t crc = 0);

/// Appends MCAP's little-endian primitives to a byte string: the content of one record.
class RecordBuilder {
 public:
  RecordBuilder& u8(std::uint8_t v);
  RecordBuilder& u16(std::uint16_t v);
  RecordBuilder& u32(std::uint32_t v);
  RecordBuilder& u64(std::uint64_t v);
  /// String: uint32 length, then the bytes.
  RecordBuilder& str(std::string_view s);
  /// Raw bytes without a length prefix.
  RecordBuilder& raw(std::string_view b);
  const std::string& content() const { return content_; }
  /// The whole record: opcode, uint64 content length, content.
  std::string record(Op op) const;

 private:
  std::string content_;
};

/// What the writer is told.
struct WriterOptions {
  std::string profile = "ros2";               ///< Header profile
  std::string library = "kfsim";             ///< Header library: who wrote the file
  std::size_t chunk_size = 1u << 20;          ///< [bytes] uncompressed; a chunk is flushed once it is this large
  int zstd_level = 3;                         ///< zstd's compression level
};

/// Writes one MCAP file record by record. Not staged: the caller writes under a temporary name and renames. Any
/// failed write or close (a full disk) throws OutputError naming the file; the file is then given up (later calls
/// throw OutputError saying so).
class Writer {
 public:
  /// Creates (truncates) @p file and writes the magic and Header. Throws OutputError naming it.
  explicit Writer(const std::filesystem::path& file, WriterOptions options = {});
  /// Gives the file up if close() did not run (no summary: the caller removes an unfinished file).
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Registers a schema (ids from 1); @p encoding e.g. "ros2msg", @p data its definition text.
  std::uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  /// Registers a channel (ids from 0) of schema @p schema_id; @p metadata as rosbag2 writes it.
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata);
  /// One message on @p channel_id, logged at @p log_time and published at @p publish_time [ns].
  void write_message(std::uint16_t channel_id, std::uint64_t log_time, std::uint64_t publish_time,
                     std::string_view data);
  /// Flushes the last chunk, writes Data End, the summary, the summary offsets, the Footer and the magic, and
  /// closes the file. Throws OutputError. Closing twice does nothing.
  void close();
  /// Gives the file up unfinished; never throws.
  void discard() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct Schema {
  std::uint16_t id = 0;
  std::string name, encoding, data;
};

struct Channel {
  std::uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0, attachment_count = 0, metadata_count = 0, chunk_count = 0;
  std::uint64_t message_start_time = 0, message_end_time = 0;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

struct ChunkIndex {
  std::uint64_t message_start_time = 0, message_end_time = 0, chunk_start_offset = 0, chunk_length = 0;
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0, uncompressed_size = 0;
};

/// One message as the reader hands it out; data valid during the callback only.
struct Message {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0, publish_time = 0;
  std::string_view data;
};

/// Reads an indexed MCAP file. Every error is a BagError naming the file and what is wrong (not an MCAP file,
/// truncated, a bad CRC, a record that does not fit, an unknown compression).
class Reader {
 public:
  /// Opens @p file, checks both magics, reads the Footer and the summary (its CRC checked). An MCAP file without
  /// a summary, or without chunk indexes while it has messages, is refused (kfsim reads indexed files only).
  explicit Reader(const std::filesystem::path& file);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const std::string& profile() const { return profile_; }
  const std::string& library() const { return library_; }
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  const Statistics& statistics() const { return statistics_; }
  const std::vector<ChunkIndex>& chunk_indexes() const { return chunk_indexes_; }

  /// Hands the messages of @p channel_ids (empty: all) to @p on_message in log-time order, ties in file order,
  /// until it returns false. Chunks holding none of the channels are not read.
  void read_messages(const std::vector<std::uint16_t>& channel_ids,
                     const std::function<bool(const Message&)>& on_message);

 private:
  struct File;
  std::unique_ptr<File> file_;
  std::filesystem::path path_;
  std::string profile_, library_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  Statistics statistics_;
  std::vector<ChunkIndex> chunk_indexes_;
};

}  // namespace kf::io::mcap

// The MCAP container from its specification (https://mcap.dev/spec): records, chunks (zstd), indexes, summary.
#include "kf/io/mcap.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>

#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"

namespace kf::io::mcap {
namespace fs = std::filesystem;

std::uint32_t crc32(std::string_view bytes, std::uint32_t crc) {
  // zlib's length is a uInt: feed large buffers in pieces
  uLong c = crc;
  while (!bytes.empty()) {
    const std::size_t n = std::min<std::size_t>(bytes.size(), 1u << 30);
    c = ::crc32(c, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(n));
    bytes.remove_prefix(n);
  }
  return static_cast<std::uint32_t>(c);
}

// ---------------------------------------------------------------------------------------------------------------
// records

namespace {

template <class T>
void put_le(std::string& out, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i)
    out.push_back(static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xff));
}

}  // namespace

RecordBuilder& RecordBuilder::u8(std::uint8_t v) { return put_le(content_, v), *this; }
RecordBuilder& RecordBuilder::u16(std::uint16_t v) { return put_le(content_, v), *this; }
RecordBuilder& RecordBuilder::u32(std::uint32_t v) { return put_le(content_, v), *this; }
RecordBuilder& RecordBuilder::u64(std::uint64_t v) { return put_le(content_, v), *this; }
RecordBuilder& RecordBuilder::str(std::string_view s) {
  u32(static_cast<std::uint32_t>(s.size()));
  return raw(s);
}
RecordBuilder& RecordBuilder::raw(std::string_view b) {
  content_.append(b);
  return *this;
}

std::string RecordBuilder::record(Op op) const {
  std::string r;
  r.reserve(9 + content_.size());
  put_le(r, static_cast<std::uint8_t>(op));
  put_le(r, static_cast<std::uint64_t>(content_.size()));
  r.append(content_);
  return r;
}

namespace {

/// A Map<string, string>: uint32 byte length, then key and value strings.
std::string string_map(const std::map<std::string, std::string>& m) {
  RecordBuilder entries;
  for (const auto& [k, v] : m) entries.str(k).str(v);
  return entries.content();
}

/// A Map<uint16, uint64>'s entries.
std::string id_map(const std::map<std::uint16_t, std::uint64_t>& m) {
  RecordBuilder entries;
  for (const auto& [k, v] : m) entries.u16(k).u64(v);
  return entries.content();
}

std::string schema_record(const Schema& s) {
  RecordBuilder b;
  b.u16(s.id).str(s.name).str(s.encoding).str(s.data);  // data: uint32-prefixed bytes
  return b.record(Op::Schema);
}

std::string channel_record(const Channel& c) {
  RecordBuilder b;
  b.u16(c.id).u16(c.schema_id).str(c.topic).str(c.message_encoding).str(string_map(c.metadata));
  return b.record(Op::Channel);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// writing

struct Writer::Impl {
  fs::path path;
  WriterOptions options;
  OutFile out;
  std::uint64_t offset = 0;     // bytes written so far = the next record's file offset
  std::uint32_t data_crc = 0;   // of every byte written before Data End
  std::string failure;          // the first error ("" = none)
  bool closed = false;

  std::vector<Schema> schemas;
  std::vector<Channel> channels;
  std::vector<ChunkIndex> chunk_indexes;
  Statistics stats;

  // the open chunk: its records uncompressed, per channel (log time, offset in the records)
  std::string chunk;
  std::uint64_t chunk_start = 0, chunk_end = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_messages;
  std::string compressed;  // reused

  void check_usable() const {
    if (!failure.empty()) throw OutputError(path.string() + ": not written after an earlier error (" + failure + ")");
    if (closed) throw OutputError(path.string() + ": written after close()");
  }

  /// Writes @p bytes at the end of the file; an error gives the file up.
  void emit(std::string_view bytes, bool in_data_section) {
    try {
      out.write(bytes);
    } catch (const OutputError& e) {
      failure = e.what();
      out = OutFile();  // descriptor closed, nothing more written
      throw;
    }
    offset += bytes.size();
    if (in_data_section) data_crc = crc32(bytes, data_crc);
  }

  /// Compresses and writes the open chunk and its message indexes; records its Chunk Index.
  void flush_chunk() {
    if (chunk.empty()) return;
    // zstd, one frame for the chunk's records
    compressed.resize(ZSTD_compressBound(chunk.size()));
    const std::size_t n = ZSTD_compress(compressed.data(), compressed.size(), chunk.data(), chunk.size(),
                                        options.zstd_level);
    if (ZSTD_isError(n) != 0) {
      failure = std::string("zstd: ") + ZSTD_getErrorName(n);
      throw OutputError(path.string() + ": cannot compress a chunk (" + failure + ")");
    }
    compressed.resize(n);

    // the Chunk record
    ChunkIndex index;
    index.message_start_time = chunk_start;
    index.message_end_time = chunk_end;
    index.chunk_start_offset = offset;
    index.compression = "zstd";
    index.compressed_size = n;
    index.uncompressed_size = chunk.size();
    RecordBuilder b;
    b.u64(chunk_start).u64(chunk_end).u64(chunk.size()).u32(crc32(chunk)).str("zstd").u64(n).raw(compressed);
    const std::string record = b.record(Op::Chunk);
    emit(record, true);
    index.chunk_length = record.size();

    // one Message Index per channel, entries in log-time order (ties in record order)
    const std::uint64_t indexes_start = offset;
    for (auto& [channel, entries] : chunk_messages) {
      std::stable_sort(entries.begin(), entries.end(), [](const auto& a, const auto& c) { return a.first < c.first; });
      RecordBuilder e;
      for (const auto& [t, at] : entries) e.u64(t).u64(at);
      RecordBuilder m;
      m.u16(channel).str(e.content());
      index.message_index_offsets[channel] = offset;
      emit(m.record(Op::MessageIndex), true);
    }
    index.message_index_length = offset - indexes_start;
    chunk_indexes.push_back(std::move(index));
    ++stats.chunk_count;
    chunk.clear();
    chunk_messages.clear();
  }
};

Writer::Writer(const fs::path& file, WriterOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->path = file;
  impl_->options = std::move(options);
  impl_->out = OutFile(file);
  impl_->emit(kMagic, true);
  RecordBuilder header;
  header.str(impl_->options.profile).str(impl_->options.library);
  impl_->emit(header.record(Op::Header), true);
}

Writer::~Writer() { discard(); }

std::uint16_t Writer::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  impl_->check_usable();
  Schema s{static_cast<std::uint16_t>(impl_->schemas.size() + 1), name, encoding, data};
  impl_->chunk += schema_record(s);  // in the chunk of its first message
  impl_->schemas.push_back(std::move(s));
  return impl_->schemas.back().id;
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, const std::string& topic,
                                  const std::string& message_encoding,
                                  const std::map<std::string, std::string>& metadata) {
  impl_->check_usable();
  Channel c{static_cast<std::uint16_t>(impl_->channels.size()), schema_id, topic, message_encoding, metadata};
  impl_->chunk += channel_record(c);
  impl_->channels.push_back(std::move(c));
  return impl_->channels.back().id;
}

void Writer::write_message(std::uint16_t channel_id, std::uint64_t log_time, std::uint64_t publish_time,
                           std::string_view data) {
  Impl& w = *impl_;
  w.check_usable();
  // the chunk's time range, the message and its index entry
  const bool first_in_chunk = w.chunk_messages.empty();
  w.chunk_start = first_in_chunk ? log_time : std::min(w.chunk_start, log_time);
  w.chunk_end = first_in_chunk ? log_time : std::max(w.chunk_end, log_time);
  w.chunk_messages[channel_id].emplace_back(log_time, w.chunk.size());
  RecordBuilder b;
  b.u16(channel_id).u32(static_cast<std::uint32_t>(w.stats.channel_message_counts[channel_id])).u64(log_time)
      .u64(publish_time).raw(data);
  w.chunk += b.record(Op::Message);

  // statistics
  w.stats.message_start_time = w.stats.message_count == 0 ? log_time : std::min(w.stats.message_start_time, log_time);
  w.stats.message_end_time = w.stats.message_count == 0 ? log_time : std::max(w.stats.message_end_time, log_time);
  ++w.stats.message_count;
  ++w.stats.channel_message_counts[channel_id];

  if (w.chunk.size() >= w.options.chunk_size) w.flush_chunk();
}

void Writer::close() {
  Impl& w = *impl_;
  if (w.closed && w.failure.empty()) return;
  w.check_usable();
  w.flush_chunk();

  // Data End: the CRC of everything before it
  RecordBuilder data_end;
  data_end.u32(w.data_crc);
  w.emit(data_end.record(Op::DataEnd), false);

  // the summary, group by group, each group's place kept for its Summary Offset
  const std::uint64_t summary_start = w.offset;
  std::uint32_t summary_crc = 0;
  std::vector<std::pair<Op, std::pair<std::uint64_t, std::uint64_t>>> groups;
  const auto group = [&](Op op, const std::string& bytes) {
    if (bytes.empty()) return;
    groups.push_back({op, {w.offset, bytes.size()}});
    summary_crc = crc32(bytes, summary_crc);
    w.emit(bytes, false);
  };
  std::string bytes;
  for (const Schema& s : w.schemas) bytes += schema_record(s);
  group(Op::Schema, bytes);
  bytes.clear();
  for (const Channel& c : w.channels) bytes += channel_record(c);
  group(Op::Channel, bytes);
  RecordBuilder st;
  w.stats.schema_count = static_cast<std::uint16_t>(w.schemas.size());
  w.stats.channel_count = static_cast<std::uint32_t>(w.channels.size());
  st.u64(w.stats.message_count).u16(w.stats.schema_count).u32(w.stats.channel_count).u32(0).u32(0)
      .u32(w.stats.chunk_count).u64(w.stats.message_start_time).u64(w.stats.message_end_time)
      .str(id_map(w.stats.channel_message_counts));
  group(Op::Statistics, st.record(Op::Statistics));
  bytes.clear();
  for (const ChunkIndex& c : w.chunk_indexes) {
    RecordBuilder b;
    b.u64(c.message_start_time).u64(c.message_end_time).u64(c.chunk_start_offset).u64(c.chunk_length)
        .str(id_map(c.message_index_offsets)).u64(c.message_index_length).str(c.compression).u64(c.compressed_size)
        .u64(c.uncompressed_size);
    bytes += b.record(Op::ChunkIndex);
  }
  group(Op::ChunkIndex, bytes);

  // summary offsets, then the footer (its CRC covers the summary through its own summary_offset_start)
  const std::uint64_t summary_offset_start = w.offset;
  bytes.clear();
  for (const auto& [op, at] : groups) {
    RecordBuilder b;
    b.u8(static_cast<std::uint8_t>(op)).u64(at.first).u64(at.second);
    bytes += b.record(Op::SummaryOffset);
  }
  summary_crc = crc32(bytes, summary_crc);
  w.emit(bytes, false);
  RecordBuilder footer;
  footer.u64(summary_start).u64(summary_offset_start).u32(0);
  std::string footer_record = footer.record(Op::Footer);
  const std::size_t crc_at = footer_record.size() - 4;  // the CRC covers the footer up to itself
  summary_crc = crc32(std::string_view(footer_record).substr(0, crc_at), summary_crc);
  for (std::size_t i = 0; i < 4; ++i) footer_record[crc_at + i] = static_cast<char>((summary_crc >> (8 * i)) & 0xff);
  w.emit(footer_record, false);
  w.emit(kMagic, false);
  try {
    w.out.close();
  } catch (const OutputError& e) {
    w.failure = e.what();
    w.out = OutFile();
    throw;
  }
  w.closed = true;
}

void Writer::discard() noexcept {
  if (!impl_) return;
  if (!impl_->closed && impl_->failure.empty()) impl_->failure = "discarded";
  impl_->out = OutFile();
}

// ---------------------------------------------------------------------------------------------------------------
// reading

namespace {

/// A malformed file: the message says what, the caller names the file.
struct Malformed {
  std::string what;
};

/// Reads little-endian primitives from a byte range, each read bounds-checked.
class Cursor {
 public:
  Cursor(std::string_view bytes, std::string what) : bytes_(bytes), what_(std::move(what)) {}
  std::size_t left() const { return bytes_.size() - at_; }
  std::size_t at() const { return at_; }
  bool done() const { return at_ == bytes_.size(); }
  template <class T>
  T get() {
    need(sizeof(T));
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i)
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[at_ + i])) << (8 * i);
    at_ += sizeof(T);
    return static_cast<T>(v);
  }
  std::string_view bytes(std::uint64_t n) {
    need(n);
    const std::string_view v = bytes_.substr(at_, static_cast<std::size_t>(n));
    at_ += static_cast<std::size_t>(n);
    return v;
  }
  std::string str() { return std::string(bytes(get<std::uint32_t>())); }
  std::string_view rest() { return bytes(left()); }

 private:
  void need(std::uint64_t n) const {
    if (n > left())
      throw Malformed{what_ + ": needs " + std::to_string(n) + " more bytes at byte " + std::to_string(at_) +
                      ", has " + std::to_string(left())};
  }
  std::string_view bytes_;
  std::size_t at_ = 0;
  std::string what_;
};

/// One record: opcode and content.
struct Record {
  Op op;
  std::string_view content;
};

/// The next record at @p c.
Record next_record(Cursor& c) {
  const auto op = static_cast<Op>(c.get<std::uint8_t>());
  const auto length = c.get<std::uint64_t>();
  return {op, c.bytes(length)};
}

std::map<std::string, std::string> read_string_map(Cursor& c, const std::string& what) {
  Cursor m(c.bytes(c.get<std::uint32_t>()), what);
  std::map<std::string, std::string> out;
  while (!m.done()) {
    std::string k = m.str();
    out[k] = m.str();
  }
  return out;
}

std::map<std::uint16_t, std::uint64_t> read_id_map(Cursor& c, const std::string& what) {
  Cursor m(c.bytes(c.get<std::uint32_t>()), what);
  std::map<std::uint16_t, std::uint64_t> out;
  while (!m.done()) {
    const auto k = m.get<std::uint16_t>();
    out[k] = m.get<std::uint64_t>();
  }
  return out;
}

Schema read_schema(std::string_view content) {
  Cursor c(content, "Schema record");
  Schema s;
  s.id = c.get<std::uint16_t>();
  s.name = c.str();
  s.encoding = c.str();
  s.data = c.str();
  return s;
}

Channel read_channel(std::string_view content) {
  Cursor c(content, "Channel record");
  Channel ch;
  ch.id = c.get<std::uint16_t>();
  ch.schema_id = c.get<std::uint16_t>();
  ch.topic = c.str();
  ch.message_encoding = c.str();
  ch.metadata = read_string_map(c, "Channel metadata");
  return ch;
}

}  // namespace

struct Reader::File {
  int fd = -1;
  std::uint64_t size = 0;
  ~File() {
    if (fd >= 0) ::close(fd);
  }
  /// @p n bytes at @p offset; throws Malformed when the file ends first.
  std::string read(std::uint64_t offset, std::uint64_t n, const char* what) const {
    if (offset > size || n > size - offset)
      throw Malformed{std::string(what) + " at byte " + std::to_string(offset) + " (" + std::to_string(n) +
                      " bytes) lies past the end of the file (" + std::to_string(size) + " bytes): truncated?"};
    std::string out(static_cast<std::size_t>(n), '\0');
    std::size_t done = 0;
    while (done < out.size()) {
      const ssize_t r = ::pread(fd, out.data() + done, out.size() - done, static_cast<off_t>(offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) throw Malformed{std::string("cannot read ") + what + ": " + (r < 0 ? std::strerror(errno) : "EOF")};
      done += static_cast<std::size_t>(r);
    }
    return out;
  }
};

Reader::Reader(const fs::path& file) : file_(std::make_unique<File>()), path_(file) {
  try {
    file_->fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (file_->fd < 0) throw Malformed{std::string("cannot open: ") + std::strerror(errno)};
    struct stat st {};
    if (::fstat(file_->fd, &st) != 0) throw Malformed{std::string("cannot look at it: ") + std::strerror(errno)};
    file_->size = static_cast<std::uint64_t>(st.st_size);

    // magic, Header
    constexpr std::uint64_t kFooterRecord = 1 + 8 + 8 + 8 + 4;
    if (file_->size < kMagic.size() || file_->read(0, kMagic.size(), "magic") != kMagic)
      throw Malformed{"is not an MCAP file: no MCAP magic (0x89 MCAP0 \\r\\n) at its start"};
    if (file_->size < 2 * kMagic.size() + kFooterRecord + 9 ||
        file_->read(file_->size - kMagic.size(), kMagic.size(), "trailing magic") != kMagic)
      throw Malformed{"no MCAP magic at its end: truncated (an unfinished or cut-off file)"};
    {
      const std::string head = file_->read(kMagic.size(), 9, "Header record");
      Cursor h(head, "Header record");
      if (static_cast<Op>(h.get<std::uint8_t>()) != Op::Header) throw Malformed{"the first record is not a Header"};
      const std::string content = file_->read(kMagic.size() + 9, h.get<std::uint64_t>(), "Header record");
      Cursor c(content, "Header record");
      profile_ = c.str();
      library_ = c.str();
    }

    // Footer; the summary and its CRC (summary start through the footer's summary_offset_start)
    const std::uint64_t footer_at = file_->size - kMagic.size() - kFooterRecord;
    const std::string footer = file_->read(footer_at, kFooterRecord, "Footer record");
    Cursor f(footer, "Footer record");
    if (static_cast<Op>(f.get<std::uint8_t>()) != Op::Footer || f.get<std::uint64_t>() != 20)
      throw Malformed{"no Footer record before the trailing magic"};
    const auto summary_start = f.get<std::uint64_t>();
    (void)f.get<std::uint64_t>();  // summary_offset_start: the summary is read whole
    const auto summary_crc = f.get<std::uint32_t>();
    if (summary_start == 0) throw Malformed{"has no summary section (not indexed); kfsim reads indexed MCAP files"};
    if (summary_start > footer_at) throw Malformed{"summary start lies past the footer"};
    const std::string summary = file_->read(summary_start, footer_at - summary_start, "summary section");
    if (summary_crc != 0) {
      const std::uint32_t crc = crc32(footer.substr(0, kFooterRecord - 4), crc32(summary));
      if (crc != summary_crc)
        throw Malformed{"bad summary CRC (the file says " + std::to_string(summary_crc) + ", its bytes give " +
                        std::to_string(crc) + "): the file is corrupt"};
    }
    Cursor s(summary, "summary section");
    bool has_statistics = false;
    while (!s.done()) {
      const Record r = next_record(s);
      if (r.op == Op::Schema) {
        Schema x = read_schema(r.content);
        schemas_[x.id] = std::move(x);
      } else if (r.op == Op::Channel) {
        Channel x = read_channel(r.content);
        channels_[x.id] = std::move(x);
      } else if (r.op == Op::Statistics) {
        Cursor c(r.content, "Statistics record");
        Statistics& t = statistics_;
        t.message_count = c.get<std::uint64_t>();
        t.schema_count = c.get<std::uint16_t>();
        t.channel_count = c.get<std::uint32_t>();
        t.attachment_count = c.get<std::uint32_t>();
        t.metadata_count = c.get<std::uint32_t>();
        t.chunk_count = c.get<std::uint32_t>();
        t.message_start_time = c.get<std::uint64_t>();
        t.message_end_time = c.get<std::uint64_t>();
        t.channel_message_counts = read_id_map(c, "Statistics channel_message_counts");
        has_statistics = true;
      } else if (r.op == Op::ChunkIndex) {
        Cursor c(r.content, "Chunk Index record");
        ChunkIndex x;
        x.message_start_time = c.get<std::uint64_t>();
        x.message_end_time = c.get<std::uint64_t>();
        x.chunk_start_offset = c.get<std::uint64_t>();
        x.chunk_length = c.get<std::uint64_t>();
        x.message_index_offsets = read_id_map(c, "Chunk Index message_index_offsets");
        x.message_index_length = c.get<std::uint64_t>();
        x.compression = c.str();
        x.compressed_size = c.get<std::uint64_t>();
        x.uncompressed_size = c.get<std::uint64_t>();
        chunk_indexes_.push_back(std::move(x));
      } else if (r.op == Op::Footer) {
        break;
      }
    }
    if (!has_statistics) throw Malformed{"the summary has no Statistics record"};
    if (statistics_.message_count > 0 && chunk_indexes_.empty())
      throw Malformed{"has messages but no chunk indexes (not indexed); kfsim reads indexed, chunked MCAP files"};
  } catch (const Malformed& e) {
    throw BagError(file.string() + ": " + e.what);
  }
}

Reader::~Reader() = default;

void Reader::read_messages(const std::vector<std::uint16_t>& channel_ids,
                           const std::function<bool(const Message&)>& on_message) {
  // the chunks that hold a wanted channel, by start time (then file order)
  std::vector<const ChunkIndex*> chunks;
  for (const ChunkIndex& c : chunk_indexes_) {
    bool wanted = channel_ids.empty();
    for (std::uint16_t id : channel_ids) wanted = wanted || c.message_index_offsets.count(id) != 0;
    if (wanted) chunks.push_back(&c);
  }
  std::stable_sort(chunks.begin(), chunks.end(), [](const ChunkIndex* a, const ChunkIndex* b) {
    return a->message_start_time < b->message_start_time ||
           (a->message_start_time == b->message_start_time && a->chunk_start_offset < b->chunk_start_offset);
  });
  const auto wanted = [&](std::uint16_t id) {
    return channel_ids.empty() || std::find(channel_ids.begin(), channel_ids.end(), id) != channel_ids.end();
  };

  // a loaded chunk: its records, its wanted messages sorted by (log time, offset), the next one to hand out
  struct Loaded {
    std::string records;
    std::vector<std::pair<std::uint64_t, Message>> messages;  // (file-order key, message)
    std::size_t next = 0;
  };
  const auto load = [&](const ChunkIndex& index) {
    const std::string where = "chunk at byte " + std::to_string(index.chunk_start_offset);
    const std::string bytes = file_->read(index.chunk_start_offset, index.chunk_length, "chunk");
    Cursor outer(bytes, where);
    const Record r = next_record(outer);
    if (r.op != Op::Chunk) throw Malformed{where + ": not a Chunk record"};
    Cursor c(r.content, where);
    (void)c.get<std::uint64_t>(), (void)c.get<std::uint64_t>();  // start and end time: the index's
    const auto uncompressed_size = c.get<std::uint64_t>();
    const auto uncompressed_crc = c.get<std::uint32_t>();
    const std::string compression = c.str();
    const std::string_view data = c.bytes(c.get<std::uint64_t>());
    auto loaded = std::make_unique<Loaded>();
    Loaded& l = *loaded;
    if (compression.empty()) {
      l.records.assign(data);
    } else if (compression == "zstd") {
      if (uncompressed_size > (std::uint64_t{1} << 34)) throw Malformed{where + ": implausible uncompressed size"};
      l.records.resize(static_cast<std::size_t>(uncompressed_size));
      const std::size_t n = ZSTD_decompress(l.records.data(), l.records.size(), data.data(), data.size());
      if (ZSTD_isError(n) != 0) throw Malformed{where + ": zstd: " + ZSTD_getErrorName(n)};
      if (n != uncompressed_size)
        throw Malformed{where + ": decompressed to " + std::to_string(n) + " bytes, expected " +
                        std::to_string(uncompressed_size)};
    } else {
      throw Malformed{where + ": compression '" + compression + "' is not supported (zstd or none)"};
    }
    if (uncompressed_crc != 0 && crc32(l.records) != uncompressed_crc)
      throw Malformed{where + ": bad CRC of its records: the file is corrupt"};
    Cursor rc(l.records, where + " records");
    while (!rc.done()) {
      const std::size_t at = rc.at();
      const Record m = next_record(rc);
      if (m.op != Op::Message) continue;
      Cursor mc(m.content, where + ": Message record");
      Message msg;
      msg.channel_id = mc.get<std::uint16_t>();
      msg.sequence = mc.get<std::uint32_t>();
      msg.log_time = mc.get<std::uint64_t>();
      msg.publish_time = mc.get<std::uint64_t>();
      msg.data = mc.rest();
      if (!wanted(msg.channel_id)) continue;
      if (channels_.count(msg.channel_id) == 0)
        throw Malformed{where + ": a message on channel " + std::to_string(msg.channel_id) +
                        ", which the summary lacks"};
      l.messages.emplace_back(index.chunk_start_offset + at, msg);  // file order: chunk offset, then record offset
    }
    std::stable_sort(l.messages.begin(), l.messages.end(),
                     [](const auto& a, const auto& b) { return a.second.log_time < b.second.log_time; });
    return loaded;
  };

  // merge: before handing out the earliest loaded message, load every chunk that may hold an earlier one
  try {
    std::vector<std::unique_ptr<Loaded>> active;  // by pointer: messages point into their records
    std::size_t next_chunk = 0;
    constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
    while (true) {
      // the loaded chunk whose next message is the earliest (kNone: none left)
      std::size_t best = kNone;
      const auto next_of = [&](std::size_t i) -> const std::pair<std::uint64_t, Message>& {
        return active[i]->messages[active[i]->next];
      };
      const auto earliest = [&] {
        best = kNone;
        for (std::size_t i = 0; i < active.size(); ++i) {
          if (active[i]->next == active[i]->messages.size()) continue;
          const auto& m = next_of(i);
          if (best == kNone || m.second.log_time < next_of(best).second.log_time ||
              (m.second.log_time == next_of(best).second.log_time && m.first < next_of(best).first))
            best = i;
        }
      };
      earliest();
      while (next_chunk < chunks.size() &&
             (best == kNone || chunks[next_chunk]->message_start_time <= next_of(best).second.log_time)) {
        active.push_back(load(*chunks[next_chunk++]));
        earliest();
      }
      if (best == kNone) break;
      Loaded& l = *active[best];
      if (!on_message(l.messages[l.next++].second)) return;
      // drop exhausted chunks
      active.erase(std::remove_if(active.begin(), active.end(),
                                  [](const auto& x) { return x->next == x->messages.size(); }),
                   active.end());
    }
  } catch (const Malformed& e) {
    throw BagError(path_.string() + ": " + e.what);
  }
}

}  // namespace kf::io::mcap

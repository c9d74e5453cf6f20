#include "mcap_writer.hpp"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

namespace gaze::monitor {
namespace {

constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
// Opcodes (spec "Records").
constexpr uint8_t kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05, kChunk = 0x06,
                  kMessageIndex = 0x07, kChunkIndex = 0x08, kStatistics = 0x0B, kMetadata = 0x0C,
                  kMetadataIndex = 0x0D, kSummaryOffset = 0x0E, kDataEnd = 0x0F;
constexpr size_t kMessageHeaderBytes = 2 + 4 + 8 + 8;  // channel_id, sequence, log_time, publish_time

const std::array<uint32_t, 256>& crc_table() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

// Little-endian appends (spec "Serialization").
void u8(std::vector<uint8_t>& o, uint8_t v) { o.push_back(v); }
void u16(std::vector<uint8_t>& o, uint16_t v) {
  o.push_back(static_cast<uint8_t>(v));
  o.push_back(static_cast<uint8_t>(v >> 8));
}
void u32(std::vector<uint8_t>& o, uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void u64(std::vector<uint8_t>& o, uint64_t v) {
  for (int i = 0; i < 8; ++i) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void put_u32_at(std::vector<uint8_t>& o, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) o[at + static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (8 * i));
}
void put_u64_at(std::vector<uint8_t>& o, size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) o[at + static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (8 * i));
}
void bytes(std::vector<uint8_t>& o, const void* p, size_t n) {
  const auto* b = static_cast<const uint8_t*>(p);
  o.insert(o.end(), b, b + n);
}
void str(std::vector<uint8_t>& o, const std::string& s) {
  u32(o, static_cast<uint32_t>(s.size()));
  bytes(o, s.data(), s.size());
}
void string_map(std::vector<uint8_t>& o, const std::map<std::string, std::string>& m) {
  const size_t at = o.size();
  u32(o, 0);
  for (const auto& [k, v] : m) {
    str(o, k);
    str(o, v);
  }
  put_u32_at(o, at, static_cast<uint32_t>(o.size() - at - 4));
}
// Opens a record: opcode and a length to fill in by end_record. Returns where the length is.
size_t begin_record(std::vector<uint8_t>& o, uint8_t opcode) {
  u8(o, opcode);
  const size_t at = o.size();
  u64(o, 0);
  return at;
}
void end_record(std::vector<uint8_t>& o, size_t at) { put_u64_at(o, at, o.size() - at - 8); }

}  // namespace

uint32_t crc32_update(uint32_t crc, const uint8_t* data, size_t n) {
  const auto& t = crc_table();
  uint32_t c = crc ^ 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = t[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

McapWriter::McapWriter(const std::string& path, const Options& options) : options_(options), path_(path) {
  if (options_.chunk_bytes < 1024) throw McapError("mcap: chunk_bytes must be >= 1024, got " + std::to_string(options_.chunk_bytes));
  if (!(options_.chunk_s > 0.0)) throw McapError("mcap: chunk_s must be > 0");
  zstd_ = ZSTD_createCCtx();
  if (!zstd_) throw McapError("mcap: ZSTD_createCCtx failed");
  ZSTD_CCtx_setParameter(static_cast<ZSTD_CCtx*>(zstd_), ZSTD_c_compressionLevel, options_.zstd_level);
  ZSTD_CCtx_setParameter(static_cast<ZSTD_CCtx*>(zstd_), ZSTD_c_checksumFlag, 0);  // the chunk has its own CRC
  // The open chunk may pass chunk_bytes by one message: room for that beyond it.
  const size_t room = static_cast<size_t>(options_.chunk_bytes) + 64 * 1024;
  chunk_.reserve(room);
  compressed_.reserve(ZSTD_compressBound(room));
  out_.reserve(ZSTD_compressBound(room) + 4096);
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    ZSTD_freeCCtx(static_cast<ZSTD_CCtx*>(zstd_));
    zstd_ = nullptr;
    throw McapError("mcap: cannot create " + path + ": " + std::strerror(errno));
  }
  out_.clear();
  bytes(out_, kMagic, sizeof kMagic);
  const size_t at = begin_record(out_, kHeader);
  str(out_, options_.profile);
  str(out_, options_.library);
  end_record(out_, at);
  write_out(out_);
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (const std::exception&) {
    // Already reported by whoever called close(); nothing more to do here.
  }
  if (fd_ >= 0) ::close(fd_);
  if (zstd_) ZSTD_freeCCtx(static_cast<ZSTD_CCtx*>(zstd_));
}

void McapWriter::write_out(const std::vector<uint8_t>& b) {
  if (fd_ < 0) throw McapError("mcap: " + path_ + " is closed");
  if (!data_ended_) data_crc_ = crc32_update(data_crc_, b.data(), b.size());
  size_t done = 0;
  while (done < b.size()) {
    const ssize_t n = ::write(fd_, b.data() + done, b.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "nothing written";
      ::close(fd_);
      fd_ = -1;
      throw McapError("mcap: write to " + path_ + " failed: " + why);
    }
    done += static_cast<size_t>(n);
  }
  offset_ += b.size();
}

void McapWriter::write_schema(std::vector<uint8_t>& o, const Schema& s) const {
  const size_t at = begin_record(o, kSchema);
  u16(o, s.id);
  str(o, s.name);
  str(o, s.encoding);
  str(o, s.data);  // uint32 length-prefixed bytes: the same layout as a string
  end_record(o, at);
}

void McapWriter::write_channel(std::vector<uint8_t>& o, const Channel& c) const {
  const size_t at = begin_record(o, kChannel);
  u16(o, c.id);
  u16(o, c.schema_id);
  str(o, c.topic);
  str(o, c.message_encoding);
  string_map(o, c.metadata);
  end_record(o, at);
}

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  if (schemas_.size() >= 0xFFFE) throw McapError("mcap: too many schemas");
  schemas_.push_back({static_cast<uint16_t>(schemas_.size() + 1), name, encoding, data});
  out_.clear();
  write_schema(out_, schemas_.back());
  write_out(out_);
  return schemas_.back().id;
}

uint16_t McapWriter::add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  if (schema_id == 0 || schema_id > schemas_.size()) {
    throw McapError("mcap: channel " + topic + ": unknown schema id " + std::to_string(schema_id));
  }
  if (channels_.size() >= 0xFFFE) throw McapError("mcap: too many channels");
  Channel c{static_cast<uint16_t>(channels_.size() + 1), schema_id, topic, message_encoding, metadata, 0, {}};
  c.index.reserve(2 * 4096);
  channels_.push_back(std::move(c));
  out_.clear();
  write_channel(out_, channels_.back());
  write_out(out_);
  return channels_.back().id;
}

uint64_t McapWriter::channel_message_count(uint16_t channel_id) const {
  return channel_id >= 1 && channel_id <= channels_.size() ? channels_[channel_id - 1u].message_count : 0;
}

void McapWriter::message(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns, uint64_t publish_time_ns,
                         std::span<const uint8_t> head, std::span<const uint8_t> body, int64_t now_mono_ns) {
  if (fd_ < 0) throw McapError("mcap: " + path_ + " is closed");
  if (channel_id == 0 || channel_id > channels_.size()) {
    throw McapError("mcap: message on unknown channel " + std::to_string(channel_id));
  }
  Channel& c = channels_[channel_id - 1u];
  const uint64_t offset_in_chunk = chunk_.size();
  u8(chunk_, kMessage);
  u64(chunk_, kMessageHeaderBytes + head.size() + body.size());
  u16(chunk_, channel_id);
  u32(chunk_, sequence);
  u64(chunk_, log_time_ns);
  u64(chunk_, publish_time_ns);
  chunk_.insert(chunk_.end(), head.begin(), head.end());
  chunk_.insert(chunk_.end(), body.begin(), body.end());
  c.index.push_back(log_time_ns);
  c.index.push_back(offset_in_chunk);
  ++c.message_count;
  if (chunk_messages_++ == 0) {
    chunk_start_time_ = chunk_end_time_ = log_time_ns;
    chunk_first_mono_ns_ = now_mono_ns;
  } else {
    chunk_start_time_ = std::min(chunk_start_time_, log_time_ns);
    chunk_end_time_ = std::max(chunk_end_time_, log_time_ns);
  }
  if (message_count_++ == 0) {
    start_time_ = end_time_ = log_time_ns;
  } else {
    start_time_ = std::min(start_time_, log_time_ns);
    end_time_ = std::max(end_time_, log_time_ns);
  }
  if (chunk_.size() >= options_.chunk_bytes) flush_chunk();
  else poll(now_mono_ns);
}

void McapWriter::poll(int64_t now_mono_ns) {
  if (chunk_messages_ > 0 && static_cast<double>(now_mono_ns - chunk_first_mono_ns_) * 1e-9 >= options_.chunk_s) {
    flush_chunk();
  }
}

void McapWriter::flush_chunk() {
  if (chunk_messages_ == 0 || fd_ < 0) return;
  const uint32_t crc = crc32_update(0, chunk_.data(), chunk_.size());
  compressed_.resize(ZSTD_compressBound(chunk_.size()));
  const size_t n = ZSTD_compress2(static_cast<ZSTD_CCtx*>(zstd_), compressed_.data(), compressed_.size(),
                                  chunk_.data(), chunk_.size());
  if (ZSTD_isError(n)) throw McapError(std::string("mcap: zstd: ") + ZSTD_getErrorName(n));
  compressed_.resize(n);

  ChunkIndex ci{chunk_start_time_, chunk_end_time_, offset_, 0, 0, n, chunk_.size(), {}};
  out_.clear();
  const size_t at = begin_record(out_, kChunk);
  u64(out_, chunk_start_time_);
  u64(out_, chunk_end_time_);
  u64(out_, chunk_.size());
  u32(out_, crc);
  str(out_, "zstd");
  u64(out_, n);
  bytes(out_, compressed_.data(), n);
  end_record(out_, at);
  ci.length = out_.size();
  // Its message indexes, right after it: one per channel with messages in it.
  for (Channel& c : channels_) {
    if (c.index.empty()) continue;
    ci.index_offsets.emplace_back(c.id, offset_ + out_.size());
    const size_t mi = begin_record(out_, kMessageIndex);
    u16(out_, c.id);
    u32(out_, static_cast<uint32_t>(c.index.size() * 8));
    for (uint64_t v : c.index) u64(out_, v);
    end_record(out_, mi);
    c.index.clear();
  }
  ci.index_length = out_.size() - ci.length;
  chunk_indexes_.push_back(std::move(ci));
  chunk_.clear();
  chunk_messages_ = 0;
  write_out(out_);
}

void McapWriter::metadata(const std::string& name, const std::map<std::string, std::string>& entries) {
  flush_chunk();
  out_.clear();
  const size_t at = begin_record(out_, kMetadata);
  str(out_, name);
  string_map(out_, entries);
  end_record(out_, at);
  metadata_indexes_.push_back({offset_, out_.size(), name});
  write_out(out_);
}

void McapWriter::close() {
  if (fd_ < 0) return;
  flush_chunk();
  out_.clear();
  const size_t at = begin_record(out_, kDataEnd);
  const size_t crc_at = out_.size();
  u32(out_, 0);
  end_record(out_, at);
  put_u32_at(out_, crc_at, data_crc_);  // the CRC of every byte before this record
  data_ended_ = true;
  write_out(out_);
  write_summary();
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) throw McapError("mcap: closing " + path_ + " failed: " + std::strerror(errno));
}

void McapWriter::write_summary() {
  // Summary: groups of one opcode each, their offsets, then the footer (spec "Summary Offset", "Footer").
  const uint64_t summary_start = offset_;
  std::vector<uint8_t> s;
  std::vector<std::array<uint64_t, 3>> groups;  // opcode, start, length
  auto group = [&](uint8_t opcode, auto&& write_records) {
    const size_t begin = s.size();
    write_records();
    if (s.size() > begin) groups.push_back({opcode, summary_start + begin, s.size() - begin});
  };
  group(kSchema, [&] {
    for (const Schema& x : schemas_) write_schema(s, x);
  });
  group(kChannel, [&] {
    for (const Channel& x : channels_) write_channel(s, x);
  });
  group(kStatistics, [&] {
    const size_t at = begin_record(s, kStatistics);
    u64(s, message_count_);
    u16(s, static_cast<uint16_t>(schemas_.size()));
    u32(s, static_cast<uint32_t>(channels_.size()));
    u32(s, 0);  // attachments
    u32(s, static_cast<uint32_t>(metadata_indexes_.size()));
    u32(s, static_cast<uint32_t>(chunk_indexes_.size()));
    u64(s, start_time_);
    u64(s, end_time_);
    const size_t map_at = s.size();
    u32(s, 0);
    for (const Channel& c : channels_) {
      u16(s, c.id);
      u64(s, c.message_count);
    }
    put_u32_at(s, map_at, static_cast<uint32_t>(s.size() - map_at - 4));
    end_record(s, at);
  });
  group(kChunkIndex, [&] {
    for (const ChunkIndex& ci : chunk_indexes_) {
      const size_t at = begin_record(s, kChunkIndex);
      u64(s, ci.start_time);
      u64(s, ci.end_time);
      u64(s, ci.offset);
      u64(s, ci.length);
      u32(s, static_cast<uint32_t>(ci.index_offsets.size() * 10));
      for (const auto& [id, off] : ci.index_offsets) {
        u16(s, id);
        u64(s, off);
      }
      u64(s, ci.index_length);
      str(s, "zstd");
      u64(s, ci.compressed_size);
      u64(s, ci.uncompressed_size);
      end_record(s, at);
    }
  });
  group(kMetadataIndex, [&] {
    for (const MetadataIndex& m : metadata_indexes_) {
      const size_t at = begin_record(s, kMetadataIndex);
      u64(s, m.offset);
      u64(s, m.length);
      str(s, m.name);
      end_record(s, at);
    }
  });
  const uint64_t summary_offset_start = summary_start + s.size();
  for (const auto& g : groups) {
    const size_t at = begin_record(s, kSummaryOffset);
    u8(s, static_cast<uint8_t>(g[0]));
    u64(s, g[1]);
    u64(s, g[2]);
    end_record(s, at);
  }
  u8(s, kFooter);
  u64(s, 8 + 8 + 4);  // a fixed length (the Footer is never extended), inside the CRC below
  u64(s, summary_start);
  u64(s, summary_offset_start);
  const uint32_t crc = crc32_update(0, s.data(), s.size());  // summary .. footer's summary_offset_start
  u32(s, crc);
  bytes(s, kMagic, sizeof kMagic);
  write_out(s);
}

}  // namespace gaze::monitor

#pragma once
// A small MCAP writer (https://mcap.dev/spec, version 0: magic 0x89 "MCAP0\r\n"),
// our own code, for the monitor's recording thread (docs/MONITORING.md,
// "MCAP recordings"):
//
//   <magic> Header [Schema, Channel]* [Chunk MessageIndex*]* [Metadata]* DataEnd
//   Summary: Schema* Channel* Statistics ChunkIndex* MetadataIndex*
//   SummaryOffset* Footer <magic>
//
// Schemas and channels are written in the data section as they are added
// (before the chunk of their first message), so that a file cut anywhere
// (kill -9) has every channel before its messages. Messages go into a chunk
// (its records compressed with zstd); the chunk is finished, followed by its
// message indexes, when it holds chunk_bytes of records or its first message
// is chunk_s old (message() and poll()): a crash loses at most the open
// chunk. close() writes the summary (the schemas and channels again,
// statistics with per-channel message counts, one chunk index per chunk) and
// the footer; every CRC (chunk records, data section, summary) is written.
//
// Memory: the chunk buffer, the compressed buffer and the per-channel message
// indexes are reserved at construction and reused (cleared, not freed), so a
// message allocates nothing once the first chunk has been filled; the chunk
// indexes grow by one entry per chunk (about one a second).
// Errors (a write failing: disk full): McapError; the writer is then unusable.
#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze::monitor {

class McapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as MCAP uses; crc: the running value (0 to start).
uint32_t crc32_update(uint32_t crc, const uint8_t* data, size_t n);

class McapWriter {
 public:
  struct Options {
    uint64_t chunk_bytes = 1 << 20;  ///< a chunk is finished once its records reach this size [bytes]
    double chunk_s = 1.0;            ///< ... or once its first message is this old [s]
    int zstd_level = 1;              ///< zstd compression level of the chunks (1: fastest)
    std::string profile;             ///< Header.profile ("" : ours mixes omgidl and ros2msg channels)
    std::string library = "gaze_monitor mcap_writer";
  };
  /// Creates (truncates) path and writes the magic and the Header. Throws McapError.
  McapWriter(const std::string& path, const Options& options);
  /// close() if still open (errors are swallowed: call close() to see them).
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// A schema (id > 0, in the order added), written now to the data section.
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  /// A channel on schema_id, written now to the data section.
  uint16_t add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});
  /// One message: its data is the concatenation of head and body (e.g. a CDR
  /// encapsulation header and the CDR stream). now_mono_ns: the monotonic
  /// clock, for the chunk's age [ns].
  void message(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns, uint64_t publish_time_ns,
               std::span<const uint8_t> head, std::span<const uint8_t> body, int64_t now_mono_ns);
  /// Finishes the open chunk when its first message is chunk_s old.
  void poll(int64_t now_mono_ns);
  /// Finishes the open chunk (if it holds anything) and writes it with its message indexes.
  void flush_chunk();
  /// A Metadata record (outside chunks: the open chunk is finished first).
  void metadata(const std::string& name, const std::map<std::string, std::string>& entries);
  /// Finishes the open chunk, writes DataEnd, the summary and the footer, closes the file.
  void close();
  bool is_open() const { return fd_ >= 0; }

  uint64_t bytes_written() const { return offset_; }
  uint64_t message_count() const { return message_count_; }
  uint64_t chunk_count() const { return chunk_indexes_.size(); }
  uint64_t channel_message_count(uint16_t channel_id) const;
  const std::string& path() const { return path_; }

 private:
  struct Channel {
    uint16_t id, schema_id;
    std::string topic, message_encoding;
    std::map<std::string, std::string> metadata;
    uint64_t message_count = 0;
    std::vector<uint64_t> index;  ///< this chunk's (log_time, offset) pairs, flattened; reserved, reused
  };
  struct Schema {
    uint16_t id;
    std::string name, encoding, data;
  };
  struct ChunkIndex {
    uint64_t start_time, end_time, offset, length, index_length, compressed_size, uncompressed_size;
    std::vector<std::pair<uint16_t, uint64_t>> index_offsets;  ///< channel id -> its message index record
  };
  struct MetadataIndex {
    uint64_t offset, length;
    std::string name;
  };
  void write_out(const std::vector<uint8_t>& bytes);  ///< to the file, counted in offset_ and the data CRC
  void write_schema(std::vector<uint8_t>& out, const Schema& s) const;
  void write_channel(std::vector<uint8_t>& out, const Channel& c) const;
  void write_summary();

  Options options_;
  std::string path_;
  int fd_ = -1;
  uint64_t offset_ = 0;    ///< bytes written to the file
  uint32_t data_crc_ = 0;  ///< CRC-32 of everything written before DataEnd (running)
  bool data_ended_ = false;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;  ///< channel id i+1 at index i
  std::vector<ChunkIndex> chunk_indexes_;
  std::vector<MetadataIndex> metadata_indexes_;
  // The open chunk.
  std::vector<uint8_t> chunk_;       ///< uncompressed records
  std::vector<uint8_t> compressed_;  ///< zstd frame of chunk_
  std::vector<uint8_t> out_;         ///< the record being written (chunk record, then message indexes)
  uint64_t chunk_start_time_ = 0, chunk_end_time_ = 0;
  int64_t chunk_first_mono_ns_ = 0;
  uint32_t chunk_messages_ = 0;
  void* zstd_ = nullptr;  ///< ZSTD_CCtx, reused
  // Statistics.
  uint64_t message_count_ = 0, start_time_ = 0, end_time_ = 0;
};

}  // namespace gaze::monitor

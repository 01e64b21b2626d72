// An independent reader of kfsim's ROS 2 bags: reads FILE.mcap with Foxglove's @mcap/core (the indexed reader,
// and the stream reader over every record, CRCs validated), decodes each message with its embedded ros2msg
// schema (@foxglove/rosmsg, @foxglove/rosmsg2-serialization on @foxglove/cdr), zstd by fzstd, and prints a JSON
// summary on stdout for tests/io/mcap_test.cpp and tests/reports/mcap_run_test.cpp to compare with what was written.
//
//   node tests/io/mcap_read.mjs NPM_PREFIX FILE.mcap [--messages]
//
// NPM_PREFIX holds node_modules (.ci/run: npm install --prefix build/npm ...). With --messages every decoded
// message is printed too (a cloud's data as its length and CRC-32, the rest field by field).
import { createRequire } from "node:module";
import { open } from "node:fs/promises";
import path from "node:path";

const [prefix, file, ...flags] = process.argv.slice(2);
if (!prefix || !file) {
  console.error("usage: node mcap_read.mjs NPM_PREFIX FILE.mcap [--messages]");
  process.exit(2);
}
const require = createRequire(path.join(path.resolve(prefix), "package.json"));
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const fzstd = require("fzstd");
const { crc32 } = require("@foxglove/crc");

const decompressHandlers = {
  zstd: (data, size) => fzstd.decompress(data, new Uint8Array(Number(size))),
};

/// JSON-safe copy of a decoded message: bigints as strings, byte arrays as {length, crc32}.
function plain(value) {
  if (typeof value === "bigint") return value.toString();
  if (value instanceof Uint8Array) return { length: value.length, crc32: crc32(value) };
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  return value;
}

/// ns since the epoch of a builtin_interfaces/Time, as a string.
const stampOf = (t) => (BigInt(t.sec) * 1000000000n + BigInt(t.nanosec)).toString();

const handle = await open(file, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    const { bytesRead } = await handle.read(buf, 0, Number(length), Number(offset));
    if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
    return buf;
  },
};

// the indexed path: summary, chunk indexes, message indexes
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const summary = {
  header: { profile: reader.header.profile, library: reader.header.library },
  statistics: {
    messageCount: reader.statistics.messageCount.toString(),
    chunkCount: reader.statistics.chunkCount,
    channelCount: reader.statistics.channelCount,
    schemaCount: reader.statistics.schemaCount,
  },
  chunks: reader.chunkIndexes.map((c) => ({ compression: c.compression, messageIndexes: c.messageIndexOffsets.size })),
  channels: {},
  topics: {},
};
const decoders = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  summary.channels[channel.topic] = {
    id,
    schema: schema.name,
    schemaEncoding: schema.encoding,
    messageEncoding: channel.messageEncoding,
    metadata: Object.fromEntries(channel.metadata),
  };
  const text = new TextDecoder().decode(schema.data);
  decoders.set(id, new MessageReader(parse(text, { ros2: true })));
}

let lastLogTime = -1n;
for await (const m of reader.readMessages({ validateCrcs: true })) {
  if (m.logTime < lastLogTime) throw new Error("messages out of log-time order");
  lastLogTime = m.logTime;
  const channel = reader.channelsById.get(m.channelId);
  const decoded = decoders.get(m.channelId).readMessage(m.data);
  const t = (summary.topics[channel.topic] ??= { count: 0, firstLogTime: m.logTime.toString() });
  t.count += 1;
  t.lastLogTime = m.logTime.toString();
  const stamp = decoded.header?.stamp ?? decoded.transforms?.[0]?.header.stamp;
  if (stamp) {
    t.firstStamp ??= stampOf(stamp);
    t.lastStamp = stampOf(stamp);
  }
  if (flags.includes("--messages")) (t.messages ??= []).push({ logTime: m.logTime.toString(), ...plain(decoded) });
}

// the stream path: every record in file order, CRCs (chunks, data section) validated
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true, includeChunks: true });
const size = Number((await handle.stat()).size);
const whole = await readable.read(0n, BigInt(size));
stream.append(whole);
const records = {};
for (let r; (r = stream.nextRecord()); ) records[r.type] = (records[r.type] ?? 0) + 1;
if (!stream.done()) throw new Error("the stream reader did not reach the end of the file");
summary.stream = records;
// the Data End record's CRC (which @mcap/core does not check) against the bytes before it, magic included
summary.dataSectionCrc = {
  recorded: reader.dataSectionCrc,
  computed: crc32(whole.subarray(0, Number(reader.dataEndOffset))),
};
await handle.close();
console.log(JSON.stringify(summary));

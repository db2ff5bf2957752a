// A real Foxglove WebSocket client (@foxglove/ws-protocol, as the Foxglove
// app speaks it) for tests/viewer.rs. It connects to `acro view`, subscribes
// to every advertised channel, decodes each ros2msg/cdr message with
// @foxglove/rosmsg2-serialization from the schema the server sent, and
// prints one JSON summary on stdout:
//   { channels: [{topic, encoding, schemaName, schemaEncoding, schemaBytes}],
//     counts: {topic: n}, firstBytes: {topic: n},
//     jointStates: [{stamp, name, position}], description: "<urdf>...", errors: [],
//     protocol: "<the subprotocol the server picked>" }
// Usage: node client.mjs ws://127.0.0.1:PORT SECONDS [TOPIC[:COUNT] ...]
// It exits early once every named topic has brought COUNT messages (default 5).
// The @foxglove packages are CommonJS: their exports come through the default import.
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = serialization;

const [url, seconds, ...waitArgs] = process.argv.slice(2);
const waitFor = waitArgs.map((arg) => {
  const [topic, count] = arg.split(":");
  return { topic, count: Number(count ?? 5) };
});
const summary = { protocol: null, channels: [], counts: {}, firstBytes: {}, jointStates: [], description: null, errors: [] };
const readers = new Map();
const topics = new Map();

// The subprotocols to offer, FOXGLOVE_SUBPROTOCOLS (comma-separated;
// default "foxglove.sdk.v1", what the Foxglove app offers). This client
// package's own name is "foxglove.websocket.v1" (ws-protocol's spec, what
// Lichtblick offers); the SDK calls the same messages "foxglove.sdk.v1".
const offered = (process.env.FOXGLOVE_SUBPROTOCOLS ?? "foxglove.sdk.v1").split(",");
const ws = new WebSocket(url, offered);
const client = new FoxgloveClient({ ws });
ws.on("open", () => { summary.protocol = ws.protocol; });

let finished = false;
function finish() {
  if (finished) return;
  finished = true;
  client.close();
  // Exit only once the summary is written: a pipe takes 64 KiB at a time,
  // and process.exit() would cut the rest.
  process.stdout.write(JSON.stringify(summary) + "\n", () => process.exit(0));
}

client.on("error", (e) => summary.errors.push(`connection: ${e?.message ?? e}`));
client.on("close", () => finish());
client.on("advertise", (channels) => {
  for (const channel of channels) {
    const schema = channel.schema ?? "";
    summary.channels.push({
      topic: channel.topic,
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding,
      schemaBytes: schema.length,
    });
    if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
      try {
        readers.set(channel.id, new MessageReader(parse(schema, { ros2: true })));
      } catch (e) {
        summary.errors.push(`${channel.topic}: schema does not parse: ${e.message}`);
      }
    }
    const subscription = client.subscribe(channel.id);
    topics.set(subscription, { topic: channel.topic, channelId: channel.id });
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const entry = topics.get(subscriptionId);
  if (!entry) return;
  const { topic, channelId } = entry;
  summary.counts[topic] = (summary.counts[topic] ?? 0) + 1;
  summary.firstBytes[topic] ??= data.byteLength;
  const reader = readers.get(channelId);
  if (!reader) return;
  let message;
  try {
    message = reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch (e) {
    summary.errors.push(`${topic}: does not decode: ${e.message}`);
    return;
  }
  if (topic.endsWith("/joint_states") && summary.jointStates.length < 4000) {
    summary.jointStates.push({
      topic,
      stamp: [message.header.stamp.sec, message.header.stamp.nanosec],
      name: message.name,
      position: Array.from(message.position),
    });
  }
  if (topic === "/robot_description") summary.description = message.data;
  if (waitFor.length && waitFor.every(({ topic, count }) => (summary.counts[topic] ?? 0) >= count)) finish();
});

setTimeout(finish, Number(seconds) * 1000);

// A Foxglove WebSocket client built on npm's @foxglove/ws-protocol: connects to URL, subscribes to the topics
// named, and prints one JSON line per channel advertised ({"advertise": ...}) and per message received
// ({"topic", "data": base64}) until the server closes the connection: exit 0 if at least COUNT messages of
// the first topic came by then, 1 if fewer, or if TIMEOUT_S passed first.
// Usage: node client.mjs URL COUNT TIMEOUT_S TOPIC [TOPIC ...]
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const [url, countText, timeoutText, ...topics] = process.argv.slice(2);
const wanted = Number(countText);
// foxglove-sdk's server speaks the protocol's newer subprotocol name; the client's default is the older one
const client = new wsProtocol.FoxgloveClient({ ws: new WebSocket(url, ["foxglove.sdk.v1"]) });
const topicBySubscription = new Map();
let received = 0;

const timer = setTimeout(() => {
  console.error(`timed out after ${timeoutText} s with ${received} of ${wanted} messages on ${topics[0]}`);
  process.exit(1);
}, Number(timeoutText) * 1000);

client.on("error", (error) => {
  console.error(`client error: ${error.message ?? error}`);
  process.exit(1);
});
client.on("serverInfo", (info) => console.log(JSON.stringify({ serverInfo: { name: info.name } })));
client.on("advertise", (channels) => {
  for (const channel of channels) {
    console.log(JSON.stringify({ advertise: channel }));
    if (topics.includes(channel.topic)) {
      topicBySubscription.set(client.subscribe(channel.id), channel.topic);
    }
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = topicBySubscription.get(subscriptionId);
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  console.log(JSON.stringify({ topic, data: bytes.toString("base64") }));
  if (topic === topics[0]) {
    received += 1;
  }
});
client.on("close", () => {
  clearTimeout(timer);
  if (received < wanted) {
    console.error(`the server closed after ${received} of ${wanted} messages on ${topics[0]}`);
  }
  process.exit(received >= wanted ? 0 : 1);
});

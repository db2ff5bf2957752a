// Parses ros2msg schemas with Foxglove's own parser (@foxglove/rosmsg, as
// the Foxglove app reads bags and WebSocket channels) and builds a reader
// for each (@foxglove/rosmsg2-serialization), for tests/viewer.rs.
// Reads {"name": "schema text", ...} as JSON on stdin; prints
// {"parsed": [names], "errors": {name: message}}.
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";

const { parse } = rosmsg;
const { MessageReader } = serialization;
let input = "";
process.stdin.on("data", (chunk) => (input += chunk));
process.stdin.on("end", () => {
  const out = { parsed: [], errors: {} };
  for (const [name, schema] of Object.entries(JSON.parse(input))) {
    try {
      const definitions = parse(schema, { ros2: true });
      new MessageReader(definitions);
      out.parsed.push(name);
    } catch (e) {
      out.errors[name] = e.message;
    }
  }
  process.stdout.write(JSON.stringify(out) + "\n");
});

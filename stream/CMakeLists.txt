# kinematch::stream: ZeroMQ subscriber, per-session incremental state,
# publisher. (Filled in by the live-service issue.)

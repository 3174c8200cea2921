"""The wire contract between vtpc processes: messages, key expressions, Zenoh flags."""

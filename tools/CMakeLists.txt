# tools: lands with its own issue (see README.md, Status).

"""The ARCOS robot protocol (reference/arcos-protocol.md): packets, and the twin served over it."""

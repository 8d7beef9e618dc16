"""The orchestrator's base: every error type, atomic file writes, signal handling and the
defaults. It imports nothing of the orchestrator above it (and nothing of ``quadsim.fmus``)."""

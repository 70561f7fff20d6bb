"""The core every layer may use: the registry, the project's error types, the one atomic
writer and provenance (package versions, git commit).  It imports nothing else of bench."""

"""The FMI layer under the master: binding, extraction cache, FMU logging, pythonfmu compatibility."""

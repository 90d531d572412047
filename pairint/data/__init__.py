"""Scene format, dataset readers, synthetic demo scenes and splits."""

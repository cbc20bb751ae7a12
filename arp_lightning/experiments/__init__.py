"""``arp experiment``: the paper's experiments as cached, resumable pipelines (section 4)."""

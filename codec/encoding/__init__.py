"""Encoder policy: how measured parameters become coded ones (parameter coding, pose search)."""

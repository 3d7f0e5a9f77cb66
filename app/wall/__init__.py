"""The instructor's lab wall: every station live on one page."""

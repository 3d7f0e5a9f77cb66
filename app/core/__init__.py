"""Settings, database, security, errors and request dependencies."""

"""nxtlab server: FastAPI application, database, dispatcher and realtime hub."""

# One image for the server and the station agents.
FROM python:3.11-slim
WORKDIR /srv/nxtlab
COPY pyproject.toml README.md alembic.ini ./
COPY app ./app
COPY hardware ./hardware
COPY frontend ./frontend
COPY migrations ./migrations
RUN pip install --no-cache-dir '.[postgres,video]'
ENV NXTLAB_HOST=0.0.0.0
EXPOSE 8000
CMD ["nxtlab", "serve"]

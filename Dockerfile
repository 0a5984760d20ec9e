# The quadteam image: every process of a team (router, simulator, agents, recorder, coordinator) runs from it.
# Everything is installed at build time; a container needs no network but its team's.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# proxsuite's wheel links OpenMP's runtime, which the slim image lacks
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/quadteam
# the sources (.dockerignore keeps out tests, runs and local environments)
COPY . .
RUN python -m pip install . && quadteam scenarios

# a results folder for `quadteam record --out /results`, mounted by compose.yaml
VOLUME ["/results"]
EXPOSE 7447/tcp
CMD ["quadteam", "--help"]

# The planning service with a Dask cluster for its batches, all from the one image of the Dockerfile:
#
#   docker compose up --build        (or: podman compose up --build)
#
# api        POST /v1/plan, /v1/min-time, ... on :8000; POST /v1/batch runs on the cluster (PLANNER_DASK_SCHEDULER)
# scheduler  `dask scheduler` on :8786 (its /health on :8787)
# worker     2 x `dask worker tcp://scheduler:8786 --nthreads 1`, one planning process each (BLAS pinned to one thread)
#
# Bigger jobs than a request holds: `planner batch` on the same cluster, from inside the network, e.g.
#   docker compose run --rm -v "$PWD:/data" api planner batch /data/in.jsonl /data/out.jsonl --scheduler tcp://scheduler:8786
# More workers: `docker compose up --scale worker=N` (one core each).

x-planner: &planner
  image: trajectory-planner:latest
  build: .
  restart: unless-stopped
  environment: &environment
    OMP_NUM_THREADS: "1"
    OPENBLAS_NUM_THREADS: "1"
    MKL_NUM_THREADS: "1"

services:
  api:
    <<: *planner
    command: ["planner", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      <<: *environment
      PLANNER_DASK_SCHEDULER: tcp://scheduler:8786
      PLANNER_WORKERS: "1"
    ports:
      - "8000:8000"
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:  # 200 once the solvers are warm (the image's own HEALTHCHECK)
      test: ["CMD", "python", "-c", "import http.client, sys; c = http.client.HTTPConnection('127.0.0.1', 8000, timeout=4); c.request('GET', '/healthz'); sys.exit(c.getresponse().status != 200)"]
      interval: 30s
      timeout: 5s
      start_period: 30s
      retries: 3

  scheduler:
    <<: *planner
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "127.0.0.1:8786:8786"
    healthcheck:  # the scheduler's HTTP /health answers "ok"
      test: ["CMD", "python", "-c", "import http.client, sys; c = http.client.HTTPConnection('127.0.0.1', 8787, timeout=4); c.request('GET', '/health'); sys.exit(c.getresponse().status != 200)"]
      interval: 10s
      timeout: 5s
      start_period: 20s
      retries: 3

  worker:
    <<: *planner
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1", "--dashboard-address", ":8789"]
    deploy:
      replicas: 2
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:  # the worker's HTTP /health answers "ok"
      test: ["CMD", "python", "-c", "import http.client, sys; c = http.client.HTTPConnection('127.0.0.1', 8789, timeout=4); c.request('GET', '/health'); sys.exit(c.getresponse().status != 200)"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 3

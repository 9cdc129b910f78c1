# Trajectory planner HTTP service (the JSON of POST /v1/plan).
#
#   docker build -t trajectory-planner .
#   docker run --rm -p 8000:8000 trajectory-planner
#
# The same image runs a Dask scheduler and its workers for batches (compose.yaml: `docker compose up`):
#   dask scheduler    and    dask worker tcp://scheduler:8786 --nthreads 1
#
# Configuration is by environment: PLANNER_WORKERS (uvicorn worker processes), PLANNER_LOG_LEVEL, the
# request caps of planner/caps.py (PLANNER_MAX_KNOTS, PLANNER_QP_MAX_WALL_TIME_S, ...) and the service
# settings of api/settings.py (PLANNER_MAX_BODY_BYTES, ...). The image needs no network at run time:
# /docs serves its own assets and everything the wheel carries is installed.

# ---- stage 1: the project's wheel. The source tree stays in this stage; only the wheel moves on, so
# the service runs from the installed package, exactly as a user's pip install would.
FROM python:3.11-slim AS wheel
WORKDIR /src
COPY . .
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /wheels .

# ---- stage 2: the runtime image. No compilers: every dependency is installed from a binary wheel.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore

# Pinocchio's wheel links the system's OpenMP runtime (libgomp.so.1), which the slim base does not carry.
# Not pinned to a Debian revision (DL3008): the base image's release fixes it, and an exact revision would
# break the build at the next point release.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*

RUN groupadd --gid 10001 planner \
    && useradd --no-log-init --uid 10001 --gid 10001 --create-home --shell /usr/sbin/nologin planner
WORKDIR /home/planner

# Dependency layer: only pyproject.toml's [project].dependencies, so a code change does not reinstall them,
# at the versions of constraints.txt (the set CI tests), so two builds of one commit get the same packages.
COPY pyproject.toml constraints.txt /tmp/
RUN python -c "import tomllib; deps = tomllib.load(open('/tmp/pyproject.toml', 'rb'))['project']['dependencies']; open('/tmp/requirements.txt', 'w').write('\n'.join(deps) + '\n')" \
    && pip install --no-cache-dir --only-binary=:all: -r /tmp/requirements.txt -c /tmp/constraints.txt \
    && rm /tmp/pyproject.toml /tmp/requirements.txt /tmp/constraints.txt

# Source layer: the project itself, without its dependencies (already above), then a check that the
# installed package imports (the working directory holds no source, so nothing imports from a tree) and
# that the image has the `dask scheduler` and `dask worker` commands compose.yaml runs.
COPY --from=wheel /wheels /tmp/wheels
RUN pip install --no-cache-dir --no-deps /tmp/wheels/*.whl \
    && rm -rf /tmp/wheels \
    && pip check \
    && python -c "import planner, api.app, planner.batch, distributed" \
    && dask scheduler --help > /dev/null \
    && dask worker --help > /dev/null

USER 10001:10001

# The compiled kernels (numba: the profiles' closed forms) are compiled here, once, into the service user's cache, so no
# request waits the ~10 s of a first compile; numba compiles again (and caches) only on a host with another CPU.
ENV PLANNER_WORKERS=1 \
    PLANNER_LOG_LEVEL=info \
    NUMBA_CACHE_DIR=/home/planner/.cache/numba
RUN python -c "import planner; planner.warm_up()"

EXPOSE 8000

# /healthz answers 200 once the solvers are warm, 503 starting before (the port opens at once); any other outcome is a failure.
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import http.client, sys; c = http.client.HTTPConnection('127.0.0.1', 8000, timeout=4); c.request('GET', '/healthz'); sys.exit(c.getresponse().status != 200)"]

CMD ["planner", "serve", "--host", "0.0.0.0", "--port", "8000"]

# ALTAR — the two commands a newcomer needs: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The pure core: type-checked with mypy --strict.
CORE := src/altar/geo.py src/altar/nmea src/altar/vehicle src/altar/guidance src/altar/control \
        src/altar/planning src/altar/estimation src/altar/protocol src/altar/pure \
        src/altar/study/distribution.py src/altar/study/sampler.py src/altar/study/tomlfile.py \
        src/altar/study/summary.py \
        src/altar/mission/session.py src/altar/mission/run.py src/altar/rtk/rtcm.py \
        src/altar/rtk/fragments.py src/altar/rtk/age.py src/altar/mission/state.py

.PHONY: venv run test lint typecheck pytest bench clean browser dashboard fuzz soak

# Field work (docs/field.md): the planner is core, its files, pictures and simulator glue shell.
CORE += src/altar/field
# The fleet supervisor (docs/fleet.md): pure and sans-IO, like the planner it cuts up.
CORE += src/altar/fleet

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

run: venv
	$(BIN)/altar acceptance

lint: venv
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench

# The shell is type-checked strictly too; only pyserial, pyproj's and playwright's missing stubs
# are tolerated there.
SHELL_MODULES := src/altar/runtime src/altar/server.py src/altar/client.py src/altar/tls.py \
        src/altar/sim src/altar/drivers src/altar/dashboard src/altar/mission \
        src/altar/study src/altar/cli/study_cmd.py \
        src/altar/mavlink src/altar/rtk \
        src/altar/recorder

SHELL_MODULES += src/altar/fieldwork src/altar/cli/field_cmd.py src/altar/cli/logsetup.py src/altar/cli/mcc_cmd.py \
        src/altar/cli/dashboard_cmd.py

# The world as its own process (altar world) and the fault injection of issue 16.
SHELL_MODULES += src/altar/cli/world_cmd.py

# Bad input at the command line (README, "Commands"): the shared argparse types, `altar`'s
# entry point and the TLS port's front door.
SHELL_MODULES += src/altar/cli/argtypes.py src/altar/cli/__init__.py src/altar/server_tls.py
SHELL_MODULES += src/altar/fleetwork src/altar/cli/fleet_cmd.py src/altar/cli/world_fleet.py

typecheck: venv
	$(BIN)/mypy --strict $(wildcard $(CORE))
	$(BIN)/mypy --strict --ignore-missing-imports $(SHELL_MODULES)

# Debian's chromium for the dashboard's browser tests: installed with apt only when running as
# root with apt-get available (as in CI) and missing; elsewhere those tests skip and say why.
browser:
	@if [ ! -x /usr/bin/chromium ] && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing chromium for the browser tests"; \
		apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; \
	fi

# A simulated robot plus the web dashboard; prints the URL to open.
dashboard: venv
	$(BIN)/altar demo-web

pytest: venv browser
	$(BIN)/pytest

test: lint typecheck pytest

bench: venv
	$(BIN)/python -m bench

# Robustness figures (docs/security.md): 10^6 inputs per decoder, garbage and intruders against
# the MCC server on loopback. A few minutes on 2 cores; not part of `make test`.
fuzz: venv
	$(BIN)/python -m bench.fuzz
	$(BIN)/python -m bench.fuzz_mavlink

# Reliability (docs/soak.md): the simulated robot for 2 robot-hours at time-scale 5 under 10 MCC
# clients, then 50 SIGKILLs at random moments; about 30 min. `make test` runs a 60 s sample and 5
# kills.
soak: venv
	$(BIN)/python -m bench.soak

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .mypy_cache .ruff_cache out

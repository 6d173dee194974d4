# Set-up for a fresh machine: `make demo` and `make test` bootstrap .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# MuJoCo's offscreen OpenGL, chosen as sim/__init__.py chooses it: the user's MUJOCO_GL if set,
# else EGL when libEGL.so.1 is installed, else OSMesa when only libOSMesa is, else egl (and
# check-system says what to install). Looked up once, and only when MUJOCO_GL is not set.
LDCONFIG_P = { ldconfig -p || /sbin/ldconfig -p; } 2>/dev/null
ifeq ($(origin MUJOCO_GL),undefined)
MUJOCO_GL := $(shell if $(LDCONFIG_P) | grep -q 'libEGL\.so\.1'; then echo egl; \
	elif $(LDCONFIG_P) | grep -q 'libOSMesa\.so'; then echo osmesa; else echo egl; fi)
endif
export MUJOCO_GL

.PHONY: demo test bench check-system clean

demo: $(STAMP)
	$(BIN)/tlfd demo --out out/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/render_rate.py

# EGL (or OSMesa) is what MuJoCo renders offscreen with; the Python wheels do not ship it.
check-system:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' || \
		{ echo "error: Python >= 3.11 is needed ($(PYTHON) is $$($(PYTHON) --version 2>&1)); set PYTHON=python3.11"; exit 1; }
	@if ! $(LDCONFIG_P) | grep -q 'libEGL\.so\.1' && ! $(LDCONFIG_P) | grep -q 'libOSMesa\.so'; then \
		echo "error: no EGL or OSMesa library for offscreen rendering; on Debian/Ubuntu run: sudo apt-get install libegl1 libgl1 libopengl0 (or libosmesa6 for software-only OSMesa)"; \
		exit 1; fi

$(STAMP): pyproject.toml | check-system
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

clean:
	rm -rf $(VENV) out

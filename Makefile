# The two commands of the README: `make demo` and `make test`.
# Each installs what it needs (Debian system libraries, .venv, the project editable) and is safe to rerun.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSTEM_PACKAGES := libusb-1.0-0 libgl1 libegl1 libgomp1 libvulkan1 mesa-vulkan-drivers libxkbcommon0 libdbus-1-3 libfontconfig1 chromium

export QT_QPA_PLATFORM ?= offscreen

.PHONY: demo test system-deps venv lint clean

demo: system-deps $(STAMP)
	$(BIN)/fusion-review info

test: system-deps $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

lint: $(STAMP)
	$(BIN)/ruff check fusion_core reviewer tests benchmarks

system-deps:
	@bash scripts/install_system_deps.sh $(SYSTEM_PACKAGES)

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

clean:
	rm -rf $(VENV) build *.egg-info

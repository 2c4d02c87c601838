# The two commands of the README: `make demo` and `make test`.
# Each installs what it needs (Debian system libraries, .venv, the project editable) and is safe to rerun.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSTEM_PACKAGES := libusb-1.0-0 libgl1 libegl1 libgomp1 libvulkan1 mesa-vulkan-drivers libxkbcommon0 libdbus-1-3 libfontconfig1 chromium
# the reviewer's window on an X server (Qt's xcb platform), and Xvfb for its screenshots
SYSTEM_PACKAGES += xvfb xauth libx11-xcb1 libxkbcommon-x11-0 libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-randr0 libxcb-render-util0 libxcb-shape0 libxcb-xkb1

export QT_QPA_PLATFORM ?= offscreen

.PHONY: demo test system-deps venv lint clean

# The sample pack: ../shared beside the project, or $FUSION_REVIEW_DATA.
DATA ?= $(or $(FUSION_REVIEW_DATA),../shared)
DEMO_OUT ?= demo-out

# Fusion of YOLOv8n-seg (live) with the weight-free LiDAR detector on the shared frames,
# baseline vs fusion evaluation, and the offline HTML report; then a drive without labels
# pre-labelled (odometry sequence 04: fusion, report, OpenLABEL export); then the command that
# opens the reviewer on the run (absolute paths: it works from any directory). Reruns skip
# finished frames.
demo: system-deps $(STAMP)
	$(BIN)/fusion-review info $(DATA)/kitti
	$(BIN)/fusion-review run $(DATA)/kitti --camera yolo:$(DATA)/models/yolov8n-seg-640.onnx \
	    --lidar clusters --config resources/configs/clusters.toml --out $(DEMO_OUT)/run --workers 2
	$(BIN)/fusion-review compare $(DEMO_OUT)/run/baseline $(DEMO_OUT)/run/fused \
	    --gt $(DATA)/kitti/training --markdown $(DEMO_OUT)/compare.md
	$(BIN)/fusion-review report $(DATA)/kitti --results $(DEMO_OUT)/run --out $(DEMO_OUT)/report --workers 2
	$(BIN)/fusion-review info $(DATA)/kitti_odometry --sequence 04
	$(BIN)/fusion-review run $(DATA)/kitti_odometry --sequence 04 --frames 0-30 \
	    --camera yolo:$(DATA)/models/yolov8n-seg-640.onnx --lidar clusters \
	    --config resources/configs/clusters.toml --out $(DEMO_OUT)/odometry04 --workers 2
	$(BIN)/fusion-review report $(DATA)/kitti_odometry --results $(DEMO_OUT)/odometry04 \
	    --out $(DEMO_OUT)/odometry04-report --workers 2
	$(BIN)/fusion-review export $(DEMO_OUT)/odometry04 --format openlabel --out $(DEMO_OUT)/odometry04-labels \
	    --force
	@echo "open the reviewer on this run: $(abspath $(BIN))/fusion-review review $(abspath $(DATA))/kitti --results $(abspath $(DEMO_OUT))/run"

# loadgroup: the tests of one xdist_group (the Ray tests share one Ray instance) run in one worker;
# the order is random (pytest-randomly; its seed is printed first: -p randomly --randomly-seed=N
# repeats it); the 15 slowest tests are listed last, to keep the time budget in view
test: system-deps $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadgroup --durations=15

lint: $(STAMP)
	$(BIN)/ruff check fusion_core reviewer tests benchmarks scripts

system-deps:
	@bash scripts/install_system_deps.sh $(SYSTEM_PACKAGES)

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@# a .venv made before open3d-cpu replaced open3d: the two builds share one folder
	$(BIN)/python -m pip uninstall --quiet --yes open3d 2>/dev/null || true
	$(BIN)/python -m pip install --quiet -e '.[dev,parity]'
	$(BIN)/python -m pip install --quiet --no-deps 'trackeval==1.3.0'
	touch $(STAMP)

clean:
	rm -rf $(VENV) build *.egg-info

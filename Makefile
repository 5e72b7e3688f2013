# One setup path for users, CI and the Docker image: `make setup`.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
PIP_LOG := $(VENV)/pip-install.log
# On a full ROS 2 install (docker/Dockerfile.ros): REQUIREMENTS=requirements-core.txt
# VENV_FLAGS=--system-site-packages, so rclpy and the messages come from /opt/ros.
REQUIREMENTS ?= requirements.txt
VENV_FLAGS ?=
# The environment every command needs is defined once, in src/acorn/environment.py.
ENV = eval "$$(PYTHONPATH=src $(PY) -m acorn.environment)" &&
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6
# what building ros_ws/src/acorn_interfaces (rosidl: C, C++ and a Python extension) needs
BUILD_PACKAGES := cmake g++ ninja-build
SYSTEM_PACKAGES := $(GL_PACKAGES) $(BUILD_PACKAGES)
INTERFACES := ros_ws/src/acorn_interfaces

.PHONY: setup system-packages ros2-cli lint test test-e2e test-all main colcon clean

setup: $(VENV)/.installed $(VENV)/.interfaces

$(VENV)/.installed: requirements.txt requirements-core.txt pyproject.toml ros_ws/src/acorn_ros/setup.py
	@$(MAKE) --no-print-directory system-packages
	test -x $(PY) || $(PYTHON) -m venv $(VENV_FLAGS) $(VENV)
	@echo "installing pinned Python packages (log: $(PIP_LOG)) ..."
	$(PY) -m pip install --disable-pip-version-check -q -r $(REQUIREMENTS) >$(PIP_LOG) 2>&1 \
	  || { grep -v '^WARNING: Location' $(PIP_LOG); exit 1; }
	$(PY) -m pip install --disable-pip-version-check -q --no-deps -e . -e ros_ws/src/acorn_ros \
	  >>$(PIP_LOG) 2>&1 || { grep -v '^WARNING: Location' $(PIP_LOG); exit 1; }
	touch $@

# The stack's messages and services (rosidl), built against the venv's ROS 2 wheels and installed
# into the venv as those wheels lay themselves out (acorn.ros_build).
$(VENV)/.interfaces: $(VENV)/.installed $(INTERFACES)/CMakeLists.txt $(INTERFACES)/package.xml \
	  $(wildcard $(INTERFACES)/msg/*.msg $(INTERFACES)/srv/*.srv)
	@echo "building acorn_interfaces into $(VENV) (log: $(VENV)/build/acorn_interfaces/build.log) ..."
	$(PY) -m acorn.ros_build install $(VENV)/build/acorn_interfaces
	touch $@

# Debian's GL libraries for headless MuJoCo rendering and the C/C++ build tools of the interfaces
# package: installed when root, else the apt line.
system-packages:
	@if dpkg -s $(SYSTEM_PACKAGES) >/dev/null 2>&1; then echo "GL libraries and build tools present"; \
	elif [ "$$(id -u)" = 0 ]; then \
	  echo "installing $(SYSTEM_PACKAGES) ..."; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(SYSTEM_PACKAGES)) >/dev/null; \
	else echo "not root: run  sudo apt-get install -y $(SYSTEM_PACKAGES)"; fi

# The real ROS 2 command-line tools (ros2 run/launch/topic/node/param/service/pkg), pure Python
# and not on PyPI: installed into the venv from their upstream Jazzy sources in ROS2_TOOLS, with a
# test-only stand-in for composition_interfaces (tools/ros2cli_standins: launch_ros imports it).
# Without ROS2_TOOLS it says so and installs nothing (the CLI tests then skip, saying why).
ROS2_TOOLS ?= ../shared/ros2-python-tools
ROS2_TOOL_DIRS := rosidl_runtime_py ros2cli/ros2cli ros2cli/ros2pkg ros2cli/ros2run ros2cli/ros2node \
	ros2cli/ros2topic ros2cli/ros2service ros2cli/ros2param ros2cli/ros2interface \
	launch/launch launch/launch_xml launch/launch_yaml launch_ros/launch_ros launch_ros/ros2launch
ros2-cli: setup
	@if [ ! -d "$(ROS2_TOOLS)" ]; then echo "ros2-cli: no $(ROS2_TOOLS) here; the ROS 2 CLI is not installed"; \
	elif [ -f $(VENV)/.ros2-cli ]; then echo "ros2 CLI present"; else \
	  echo "installing the ROS 2 CLI from $(ROS2_TOOLS) (log: $(PIP_LOG)) ..." && \
	  rm -rf $(VENV)/ros2-python-tools && mkdir -p $(VENV)/ros2-python-tools && \
	  for archive in $(ROS2_TOOLS)/*.tar.gz; do tar xzf $$archive -C $(VENV)/ros2-python-tools || exit 1; done && \
	  $(PY) -m pip install --disable-pip-version-check -q osrf-pycommon==2.0.2 wheel >>$(PIP_LOG) 2>&1 && \
	  for dir in $(ROS2_TOOL_DIRS); do \
	    $(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
	      $(VENV)/ros2-python-tools/$$dir >>$(PIP_LOG) 2>&1 || { tail -20 $(PIP_LOG); exit 1; }; done && \
	  $(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
	    tools/ros2cli_standins/composition_interfaces >>$(PIP_LOG) 2>&1 && \
	  touch $(VENV)/.ros2-cli; fi

# Static checks (ruff and mypy, configured in pyproject.toml); .ci/run runs them before the tests.
lint: setup $(VENV)/.lint
	$(VENV)/bin/ruff check src ros_ws/src tests tools
	$(VENV)/bin/mypy

$(VENV)/.lint: requirements-lint.txt
	$(PY) -m pip install --disable-pip-version-check -q -r requirements-lint.txt >>$(PIP_LOG) 2>&1 \
	  || { grep -v '^WARNING: Location' $(PIP_LOG); exit 1; }
	touch $@

# The fast default suite (slow tests excluded by pyproject's addopts).
test: setup
	$(ENV) $(PY) -m pytest -q

# End-to-end checks through real processes and DDS that the issues name (slow-marked; 30 tests,
# 12 min on a loaded 2-core machine): whole episodes through the launcher, ROS = in-process loop,
# clean shutdown, killed node, outside resets and foreign stacks, `ros2 run`-style start, the real
# ROS 2 CLI, a real sweep with resume and a killed worker, a short chaos soak, a Ray sweep against
# a loopback head.
E2E_TESTS := tests/ros/test_launcher.py tests/ros/test_executor_equality.py tests/ros/test_chaos.py tests/ros/test_colcon_and_ros2_run.py tests/ros/test_ros2_cli.py tests/ros/test_realtime_episode.py tests/ros/test_across_hosts.py \
	tests/evaluation/test_end_to_end.py tests/evaluation/test_ray_backend.py
test-e2e: setup ros2-cli
	$(ENV) $(PY) -m pytest -q -m slow $(E2E_TESTS)

test-all: setup
	$(ENV) $(PY) -m pytest -q -m ''

# Both packages of ros_ws (acorn_interfaces with CMake against the venv's ROS 2, acorn_ros).
colcon: setup
	$(ENV) cd ros_ws && AMENT_PREFIX_PATH=$${AMENT_PREFIX_PATH:+$$AMENT_PREFIX_PATH:}$(abspath $(VENV)) \
	  ../$(PY) -m colcon build --base-paths src --cmake-args $$(../$(PY) -m acorn.ros_build cmake-args)

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log

# The main job on the shipped default: the compact ACT and ACT-ACORN checkpoints under NORMAL
# noise through the full ROS stack, one bag per episode under bags/main/, then Table I and the
# TDL plots under bags/main/report/. Running it again resumes (finished episodes are kept); once a
# shipped checkpoint changed, the old folder is refused: remove it, or set MAIN_OUT to another.
MAIN_EPISODES ?= 10
MAIN_OUT ?= bags/main
main: setup
	$(ENV) $(VENV)/bin/acorn eval \
	  --policy act=checkpoints/act_compact --policy acorn=checkpoints/acorn_compact \
	  --noise normal --episodes $(MAIN_EPISODES) --seed 1000 --workers 2 \
	  --references checkpoints/references.safetensors --out $(MAIN_OUT)

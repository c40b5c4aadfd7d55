# ibvsplan developer entry points.  On a fresh machine:
#   make demo   - create .venv, install ibvsplan, make the sample data (datasets/), run the paper-replica
#                 demo into demo_out/
#   make test   - create .venv, install ibvsplan with the test and video extras, run the test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= demo_out

.PHONY: install demo test bench datasets pipeline images readme-log interop clean

# setuptools' editable install of the mapped folder cli/ -> ibvsplan.cli uses a meta path finder and says so
# with a boxed "Editable installation ... be careful with folders ... same name as your package" notice: the
# layout is deliberate (no top-level `cli` on sys.path), so the notice is filtered (PIP_ENV)
PIP_ENV := PYTHONWARNINGS="ignore:Editable installation"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(PIP_ENV) $(BIN)/python -m pip install --quiet -e '.[test,video]'
	touch $@

install: $(STAMP)

demo: $(STAMP) datasets
	$(BIN)/ibvsplan demo --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# sample bags and an image pair, made by the project's own code (deterministic; not committed)
datasets/truth.yaml: datasets/make_datasets.py $(STAMP)
	$(BIN)/python datasets/make_datasets.py --force

datasets: datasets/truth.yaml

# the worked Makefile example: sample bags + image pair -> estimate -> plan -> render
pipeline: datasets
	$(MAKE) -f datasets/Makefile.example -j2 IBVSPLAN=$(abspath $(BIN))/ibvsplan

# the pictures of the README and docs (docs/img), from the demo, the simulation and the sample bag
images: $(STAMP)
	$(BIN)/python docs/make_images.py

# the README's sample log lines (what the Quick start prints), from a real run on the sample data
readme-log: datasets
	$(BIN)/python docs/readme_log.py

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_plan.py
	$(BIN)/python benchmarks/bench_pipeline.py
	$(BIN)/python benchmarks/bench_batch.py

# Machine Vision Toolbox for Python's IBVS tracks a plan (optional extra `interop`, in its own venv:
# it brings opencv-python + opencv-contrib-python, which would share cv2 with opencv-python-headless)
INTEROP := .venv-interop
$(INTEROP)/.installed-stamp: pyproject.toml
	$(PYTHON) -m venv $(INTEROP)
	$(INTEROP)/bin/python -m pip install --quiet --upgrade pip
	$(PIP_ENV) $(INTEROP)/bin/python -m pip install --quiet -e '.[test,interop]'
	touch $@

interop: $(INTEROP)/.installed-stamp
	$(INTEROP)/bin/python examples/mvtb_track.py
	$(INTEROP)/bin/python -m pytest -q tests/test_interop_mvtb.py

clean:
	rm -rf $(VENV) $(INTEROP) $(OUT) .pytest_cache build *.egg-info datasets/bags datasets/pairs datasets/out datasets/truth.yaml datasets/camera_info.yaml

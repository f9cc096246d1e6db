# RSC workspace. `make demo` and `make test` are the two commands of the README.
SHELL := /bin/bash
.DEFAULT_GOAL := help
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))

.PHONY: help setup test lint demo lock clean

help:
	@echo "make setup   create .venv, install pinned dependencies, build the workspace (idempotent)"
	@echo "make test    setup, then ruff and every test (what CI runs)"
	@echo "make demo    setup, then the closed-loop slip trial with its report"
	@echo "make lock    re-pin requirements.lock from requirements.in"
	@echo "make clean   remove build/ and install/ (keeps .venv)"

setup:
	@bash $(ROOT)/tools/setup.sh

test: setup
	@bash $(ROOT)/tools/test.sh

lint: setup
	@cd $(ROOT) && .venv/bin/ruff check . && .venv/bin/ruff format --check .

demo: setup
	@$(ROOT)/rsc demo

lock:
	@cd $(ROOT) && rm -rf build/lockvenv && python3.11 -m venv build/lockvenv \
	  && build/lockvenv/bin/pip install -r requirements.in \
	  && build/lockvenv/bin/python tools/freeze_lock.py > requirements.lock && rm -rf build/lockvenv

clean:
	rm -rf $(ROOT)/build $(ROOT)/install $(ROOT)/log

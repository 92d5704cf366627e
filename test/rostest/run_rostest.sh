#!/bin/bash
# Runs one rostest file (ctest calls this with the workspace environment already sourced).
set -eu
exec rostest "$1"

#!/usr/bin/env bash
# check_errors.sh SOURCE_DIR: every InputError in the library and the program names where it
# comes from, a file or a key (docs/architecture.md, "Errors"). Lists those with an empty
# location and fails.
cd "${1:-.}" || exit 2
if grep -rnE 'InputError\(\{\}|InputError\(\{"", 0, 0, ""\}' engine calib apps --include=*.cc --include=*.h |
    grep -v '_test\.cc:'; then
  echo "check_errors: the InputErrors above have no location (give the file, or the key or option)"
  exit 1
fi
echo "check_errors: every InputError has a location"

"""Helpers shared by several test files: tiny data, tiny settings, small runs.

Test files import them from here (`from helpers.shards import panorama_shards`), never from another test file: a
test file importing another runs that file's import-time code and couples the two. pytest puts tests/ on sys.path
(rootdir conftest, prepend import mode), so `helpers` imports as conftest does.
"""

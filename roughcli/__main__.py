from roughcli.cli import console_main

if __name__ == "__main__":  # guard: dask/multiprocessing workers re-import __main__
    console_main()

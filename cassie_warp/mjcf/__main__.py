from cassie_warp.mjcf.build import main

main()

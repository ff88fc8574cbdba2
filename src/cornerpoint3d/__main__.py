from cornerpoint3d.cli import main

raise SystemExit(main())

from cornerpoint3d.commands.main import main

raise SystemExit(main())

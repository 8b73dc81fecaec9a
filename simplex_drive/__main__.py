from simplex_drive.cli import main

raise SystemExit(main())

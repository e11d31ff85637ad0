from tmill.cli import main

raise SystemExit(main())

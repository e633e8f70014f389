from evaltool.cli.main import main

raise SystemExit(main())

"""The wizard's pages: thin views that call `app.controller.WizardController` only."""

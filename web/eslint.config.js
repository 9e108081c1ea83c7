// The dashboard's lint rules, run from the repository's root (deploy/format.sh --check:
// `eslint -c web/eslint.config.js web tests/browser`): eslint's recommended set, the browser's
// globals for the page and node's for its tests, and the size rule of the project's style: no
// function of the page or of its tests over 60 lines.
import js from '@eslint/js';
import globals from 'globals';

export default [
  { ignores: ['web/node_modules/**'] },
  js.configs.recommended,
  {
    files: ['web/js/**/*.js'],
    languageOptions: { ecmaVersion: 2023, sourceType: 'module', globals: globals.browser },
    rules: {
      'max-lines-per-function': ['error', { max: 60 }],
      'no-unused-vars': ['error', { args: 'none' }],
    },
  },
  {
    files: ['web/eslint.config.js', 'tests/browser/**/*.mjs'],
    languageOptions: {
      ecmaVersion: 2023,
      sourceType: 'module',
      globals: { ...globals.node, ...globals.browser },
    },
    rules: {
      'max-lines-per-function': ['error', { max: 60 }],
      'no-unused-vars': ['error', { args: 'none' }],
    },
  },
];

mod correspondence;
mod lex;
mod off;
